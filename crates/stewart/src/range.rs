//! Valid ranges of config values and how an invalid one is reported.
//!
//! [`crate::Geometry::new`], [`crate::LegController::new`] and
//! [`crate::WorkspaceLimiter::new`] report a bad value as
//! "`` `<key>` = <value> is out of range; valid: <range in words with unit> ``",
//! the form of the rest of the workspace (vpp-model's `ParamError::OutOfRange`),
//! so a user reads one kind of message whichever crate refused the value.

/// One end of a [`Range`].
#[derive(Debug, Clone, Copy)]
enum End {
    /// No bound on this side (still finite).
    Unbounded,
    /// The end itself is outside.
    Open(f64),
    /// The end itself is inside.
    Closed(f64),
}

/// A valid range of finite numbers in `unit`, with an optional note on where
/// a derived end comes from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Range {
    lo: End,
    hi: End,
    unit: &'static str,
    note: &'static str,
}

impl Range {
    const fn new(lo: End, hi: End, unit: &'static str) -> Range {
        Range {
            lo,
            hi,
            unit,
            note: "",
        }
    }

    /// Any finite number in `unit`.
    pub(crate) const fn finite(unit: &'static str) -> Range {
        Range::new(End::Unbounded, End::Unbounded, unit)
    }

    /// `(0, inf)` in `unit`.
    pub(crate) const fn positive(unit: &'static str) -> Range {
        Range::new(End::Open(0.0), End::Unbounded, unit)
    }

    /// `[lo, inf)` in `unit`.
    pub(crate) const fn at_least(lo: f64, unit: &'static str) -> Range {
        Range::new(End::Closed(lo), End::Unbounded, unit)
    }

    /// `[lo, hi]` in `unit`.
    pub(crate) const fn closed(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Closed(lo), End::Closed(hi), unit)
    }

    /// `(lo, hi)` in `unit`.
    pub(crate) const fn open(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Open(lo), End::Open(hi), unit)
    }

    /// `(lo, hi]` in `unit`.
    pub(crate) const fn open_closed(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Open(lo), End::Closed(hi), unit)
    }

    /// The same range with a note, e.g. where a derived end comes from.
    pub(crate) const fn note(self, note: &'static str) -> Range {
        Range { note, ..self }
    }

    /// True if `v` is finite and inside (false for NaN and infinities).
    pub(crate) fn contains(&self, v: f64) -> bool {
        let above = match self.lo {
            End::Unbounded => true,
            End::Open(lo) => v > lo,
            End::Closed(lo) => v >= lo,
        };
        let below = match self.hi {
            End::Unbounded => true,
            End::Open(hi) => v < hi,
            End::Closed(hi) => v <= hi,
        };
        v.is_finite() && above && below
    }

    /// `Ok(value)` if it is finite and `ok(value)` holds, else `Err` with the
    /// range in words. For ranges whose check is not literally [`Self::contains`]
    /// (a derived end computed the other way round).
    pub(crate) fn check_with(&self, value: f64, ok: impl Fn(f64) -> bool) -> Result<f64, String> {
        if value.is_finite() && ok(value) {
            Ok(value)
        } else {
            Err(self.describe())
        }
    }

    /// `Ok(value)` if the range contains it, else `Err` with the range in words.
    pub(crate) fn check(&self, value: f64) -> Result<f64, String> {
        self.check_with(value, |v| self.contains(v))
    }

    /// The range in words, e.g. `a number in (0, 0.1] s`, `a number > 0 m/s`.
    pub(crate) fn describe(&self) -> String {
        let range = match (self.lo, self.hi) {
            (End::Unbounded, End::Unbounded) => "a finite number".to_string(),
            (End::Open(lo), End::Unbounded) => format!("a number > {lo}"),
            (End::Closed(lo), End::Unbounded) => format!("a number >= {lo}"),
            (End::Unbounded, End::Open(hi)) => format!("a number < {hi}"),
            (End::Unbounded, End::Closed(hi)) => format!("a number <= {hi}"),
            (End::Open(lo) | End::Closed(lo), End::Open(hi) | End::Closed(hi)) => {
                let open = if matches!(self.lo, End::Open(_)) {
                    "("
                } else {
                    "["
                };
                let close = if matches!(self.hi, End::Open(_)) {
                    ")"
                } else {
                    "]"
                };
                format!("a number in {open}{lo}, {hi}{close}")
            }
        };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let note = if self.note.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.note)
        };
        format!("{range}{unit}{note}")
    }
}
