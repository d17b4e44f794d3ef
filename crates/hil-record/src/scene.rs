//! The 3D scene for Foxglove's 3D panel: `foxglove.FrameTransform` on `/tf` and
//! `foxglove.SceneUpdate` on `/scene` (protobuf, the `foxglove` crate's message types).
//!
//! Frames (one root, `world`; 3D z up; the model's sagittal plane is the x-z plane, its
//! `(x, y)` mapped to `(x, 0, y)`):
//!
//! ```text
//! world ─┬─ trunk           CoM, pitched by phi_VPP about +y
//!        └─ bench           the bench's sagittal frame W, 1.2 m to the model's right (fixed)
//!             ├─ stewart_base     T_WB (the hexapod hangs from it)
//!             │    └─ stewart_plate   the plate pose, from the measured foot pose
//!             └─ foot              the interface point (sensor frame), measured
//! ```

use foxglove::messages::{
    line_primitive, ArrowPrimitive, Color, CubePrimitive, FrameTransform, LinePrimitive, Point3,
    Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3 as V3};
use transfer::{Mounting, SagittalPose};
use vpp_model::Sample;

/// Where the bench sits in the world (beside the walking model), m.
pub const BENCH_OFFSET_Y_M: f64 = -1.2;
/// GRF arrow length per body weight, m.
pub const ARROW_M_PER_BW: f64 = 0.5;

/// The parts of the bench that do not move: mounting, anchors, foot sole.
#[derive(Debug, Clone, Copy)]
pub struct BenchScene {
    /// The platform's mounting in the bench world W.
    pub mounting: Mounting,
    /// Base joint centres, base frame, m.
    pub base_anchors_m: [V3<f64>; 6],
    /// Plate joint centres, plate frame, m.
    pub top_anchors_m: [V3<f64>; 6],
    /// Heel behind the pylon axis, m.
    pub heel_length_m: f64,
    /// Forefoot ahead of the pylon axis, m.
    pub forefoot_length_m: f64,
    /// Interface point above the sole, m.
    pub foot_height_m: f64,
}

/// A timestamp from nanoseconds.
pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn v(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}
fn p(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}
fn p2(a: [f64; 2]) -> Point3 {
    p(a[0], 0.0, a[1])
}
fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}
fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}
fn pose_at(x: f64, y: f64, z: f64, q: Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(v(x, y, z)),
        orientation: Some(q),
    })
}
const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

fn transform(ns: u64, parent: &str, child: &str, iso: &Isometry3<f64>) -> FrameTransform {
    let t = iso.translation.vector;
    FrameTransform {
        timestamp: Some(timestamp(ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(v(t.x, t.y, t.z)),
        rotation: Some(quat(&iso.rotation)),
    }
}

fn lines(points: Vec<Point3>, thickness: f64, c: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: pose_at(0.0, 0.0, 0.0, IDENTITY),
        thickness,
        scale_invariant: false,
        points,
        color: c,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn sphere(at: Point3, d: f64, c: Option<Color>) -> SpherePrimitive {
    SpherePrimitive {
        pose: pose_at(at.x, at.y, at.z, IDENTITY),
        size: Some(v(d, d, d)),
        color: c,
    }
}

/// An arrow from `from` along `dir` (x-z plane), `length_m` long.
fn arrow(from: Point3, dir: [f64; 3], length_m: f64, c: Option<Color>) -> Option<ArrowPrimitive> {
    let d = V3::new(dir[0], dir[1], dir[2]);
    if !(length_m.is_finite() && length_m > 1e-3) || d.norm() < 1e-12 {
        return None;
    }
    let q = UnitQuaternion::rotation_between(&V3::x(), &d)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&V3::z_axis(), std::f64::consts::PI));
    let head = (0.2 * length_m).min(0.05);
    Some(ArrowPrimitive {
        pose: pose_at(from.x, from.y, from.z, quat(&q)),
        shaft_length: length_m - head,
        shaft_diameter: 0.01,
        head_length: head,
        head_diameter: 0.03,
        color: c,
    })
}

fn entity(ns: u64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(ns)),
        frame_id: frame.to_string(),
        id: id.to_string(),
        frame_locked: true,
        ..Default::default()
    }
}

/// The frame transforms of the model (`world -> trunk`).
pub fn model_transforms(ns: u64, s: &Sample) -> Vec<FrameTransform> {
    let iso = Isometry3::from_parts(
        nalgebra::Translation3::new(s.com_m[0], 0.0, s.com_m[1]),
        UnitQuaternion::from_axis_angle(&V3::y_axis(), s.pitch_rad),
    );
    vec![transform(ns, "world", "trunk", &iso)]
}

/// The stick figure: ground, trunk, CoM, VPP, hip, both legs, CoPs, GRF arrows.
pub fn model_entities(ns: u64, s: &Sample, body_weight_n: f64) -> Vec<SceneEntity> {
    let mut ground = entity(ns, "world", "ground");
    let gx = s.com_m[0];
    ground.cubes.push(CubePrimitive {
        pose: pose_at(gx, 0.0, -0.005, IDENTITY),
        size: Some(v(6.0, 0.6, 0.01)),
        color: Some(Color {
            r: 0.55,
            g: 0.55,
            b: 0.5,
            a: 0.6,
        }),
    });
    let mut com = entity(ns, "trunk", "com");
    com.spheres
        .push(sphere(p(0.0, 0.0, 0.0), 0.08, color(0.9, 0.3, 0.1)));
    let mut body = entity(ns, "world", "amputee");
    let hip = p2(s.hip_m);
    let vpp = p2(s.vpp_m);
    // The trunk: from the hip through the CoM and the VPP, 0.1 m beyond it.
    let up = [s.vpp_m[0] - s.hip_m[0], s.vpp_m[1] - s.hip_m[1]];
    let n = (up[0] * up[0] + up[1] * up[1]).sqrt().max(1e-9);
    let head = p2([s.vpp_m[0] + 0.1 * up[0] / n, s.vpp_m[1] + 0.1 * up[1] / n]);
    body.lines
        .push(lines(vec![hip, head], 0.04, color(0.2, 0.3, 0.8)));
    body.spheres.push(sphere(hip, 0.05, color(0.2, 0.2, 0.2)));
    body.spheres.push(sphere(vpp, 0.04, color(0.9, 0.8, 0.1)));
    let mut arrows = entity(ns, "world", "grf");
    for (leg, c) in [
        (&s.left, color(0.1, 0.6, 0.2)),
        (&s.right, color(0.8, 0.1, 0.6)),
    ] {
        let foot = if leg.stance && leg.foot_point_x_m.is_finite() {
            [leg.foot_point_x_m, 0.0]
        } else {
            [
                s.hip_m[0] - leg.length_m * leg.axis_up[0],
                s.hip_m[1] - leg.length_m * leg.axis_up[1],
            ]
        };
        body.lines.push(lines(vec![hip, p2(foot)], 0.025, c));
        if leg.stance && leg.cop_x_m.is_finite() {
            let cop = p(leg.cop_x_m, 0.0, 0.0);
            body.spheres.push(sphere(cop, 0.035, color(0.9, 0.1, 0.1)));
            let f = (leg.grf_n[0].powi(2) + leg.grf_n[1].powi(2)).sqrt();
            if let Some(a) = arrow(
                cop,
                [leg.grf_n[0], 0.0, leg.grf_n[1]],
                ARROW_M_PER_BW * f / body_weight_n,
                color(0.9, 0.2, 0.1),
            ) {
                arrows.arrows.push(a);
            }
        }
    }
    // The amputee's interface point on the right leg.
    if s.upper_length_m.is_finite() {
        body.spheres.push(sphere(
            p2(s.command.position_m),
            0.035,
            color(0.1, 0.1, 0.1),
        ));
    }
    vec![ground, com, body, arrows]
}

/// The frame transforms of the bench for its measured foot pose.
pub fn bench_transforms(ns: u64, b: &BenchScene, foot: &SagittalPose) -> Vec<FrameTransform> {
    let bench = Isometry3::translation(0.0, BENCH_OFFSET_Y_M, 0.0);
    let plate = b.mounting.plate_pose(foot).to_isometry();
    vec![
        transform(ns, "world", "bench", &bench),
        transform(ns, "bench", "stewart_base", &b.mounting.world_from_base),
        transform(ns, "stewart_base", "stewart_plate", &plate),
        transform(ns, "bench", "foot", &foot.to_isometry()),
    ]
}

/// The platform (base, six legs, top plate), the bench's ground plate, the foot and the
/// measured force on it.
pub fn bench_entities(
    ns: u64,
    b: &BenchScene,
    foot: &SagittalPose,
    sensor_force_n: [f64; 3],
    body_weight_n: f64,
) -> Vec<SceneEntity> {
    let plate = b.mounting.plate_pose(foot).to_isometry();
    let mut ground = entity(ns, "bench", "bench_ground");
    ground.cubes.push(CubePrimitive {
        pose: pose_at(0.0, 0.0, -0.01, IDENTITY),
        size: Some(v(1.0, 0.6, 0.02)),
        color: color(0.4, 0.4, 0.45),
    });
    let mut base = entity(ns, "stewart_base", "platform_base_legs");
    let pt = |a: &V3<f64>| p(a.x, a.y, a.z);
    let mut ring = Vec::new();
    for i in 0..6 {
        ring.push(pt(&b.base_anchors_m[i]));
        ring.push(pt(&b.base_anchors_m[(i + 1) % 6]));
    }
    base.lines.push(lines(ring, 0.02, color(0.3, 0.3, 0.3)));
    let mut legs = Vec::new();
    for i in 0..6 {
        let top = plate * nalgebra::Point3::from(b.top_anchors_m[i]);
        legs.push(pt(&b.base_anchors_m[i]));
        legs.push(p(top.x, top.y, top.z));
    }
    base.lines.push(lines(legs, 0.025, color(0.85, 0.55, 0.1)));
    let mut top = entity(ns, "stewart_plate", "platform_top");
    let mut ring = Vec::new();
    for i in 0..6 {
        ring.push(pt(&b.top_anchors_m[i]));
        ring.push(pt(&b.top_anchors_m[(i + 1) % 6]));
    }
    top.lines.push(lines(ring, 0.03, color(0.2, 0.5, 0.8)));
    let mut f = entity(ns, "foot", "foot");
    let h = b.foot_height_m;
    let heel = p(-b.heel_length_m, 0.0, -h);
    let toe = p(b.forefoot_length_m, 0.0, -h);
    let o = p(0.0, 0.0, 0.0);
    f.lines.push(lines(
        vec![o, heel, o, toe, heel, toe, o, p(0.0, 0.0, 0.12)],
        0.02,
        color(0.1, 0.1, 0.1),
    ));
    let fm =
        (sensor_force_n[0].powi(2) + sensor_force_n[1].powi(2) + sensor_force_n[2].powi(2)).sqrt();
    if let Some(a) = arrow(
        p(0.0, 0.0, -h),
        sensor_force_n,
        ARROW_M_PER_BW * fm / body_weight_n,
        color(0.9, 0.2, 0.1),
    ) {
        f.arrows.push(a);
    }
    vec![ground, base, top, f]
}

/// A scene update of these entities.
pub fn update(entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
