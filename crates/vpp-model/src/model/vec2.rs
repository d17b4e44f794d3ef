//! Arithmetic on 2-D vectors stored as `[f64; 2]`, the form every vector of the public samples
//! has. Each helper is the formula written out, in the order written (Rust never fuses or
//! reorders floating-point operations), so a step is bitwise the same whether it calls these
//! or spells them out.

/// `v` rotated by +90 degrees (counter-clockwise).
#[inline]
pub(super) fn perp(v: [f64; 2]) -> [f64; 2] {
    [-v[1], v[0]]
}

/// Scalar product `a . b`.
#[inline]
pub(super) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// z component of the cross product `a x b` (positive when `b` is counter-clockwise of `a`).
#[inline]
pub(super) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// `a - b`.
#[inline]
pub(super) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Euclidean length `sqrt(a_x^2 + a_y^2)`.
#[inline]
pub(super) fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

/// `a` times the scalar `s`.
#[inline]
pub(super) fn scale(a: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] * s, a[1] * s]
}
