//! The periodic-gait finder (`vpp_model::periodic::find`) and the stride-to-stride stabiliser
//! (`[model.stabiliser]`): fixed points of the left-midstance return map.

use vpp_model::periodic::{
    find, section_scale, stride, FindError, FinderSettings, FixedPoint, FreeParameter,
    SectionDetector, SectionState,
};
use vpp_model::sim::{run, StopRule};
use vpp_model::{default_config, ModelConfig, ModelKind, StabiliserConfig};

fn free(key: &str, lo: f64, hi: f64) -> FreeParameter {
    FreeParameter {
        key: key.to_string(),
        lo,
        hi,
    }
}

fn table1() -> ModelConfig {
    toml::from_str::<toml::Table>(include_str!("../../../configs/insam2021-table1.toml"))
        .map(|t| t["model"].clone().try_into().unwrap())
        .unwrap()
}

fn default_toml() -> ModelConfig {
    toml::from_str::<toml::Table>(include_str!("../../../configs/default.toml"))
        .map(|t| t["model"].clone().try_into().unwrap())
        .unwrap()
}

/// The foot geometry of Eq. (9) free (the energy the default twin loses per stride is closed
/// by it, see the README), and the stabiliser's gain.
fn foot_geometry() -> Vec<FreeParameter> {
    vec![
        free("cop_shift.heel_length_m", 0.03, 0.12),
        free("cop_shift.forefoot_length_m", 0.05, 0.2),
        free("cop_shift.takeoff_angle_deg", 100.0, 135.0),
        free("stabiliser.speed_gain_deg_per_mps", -60.0, 0.0),
    ]
}

fn twin_gait() -> FixedPoint {
    find(
        &default_config(),
        ModelKind::Amputee,
        &foot_geometry(),
        &FinderSettings::default(),
        |_| {},
    )
    .expect("the default twin has a periodic gait with the foot geometry free")
}

/// Largest |a - b| / scale over the section coordinates.
fn scaled_distance(a: &SectionState, b: &SectionState, scale: &SectionState) -> f64 {
    (0..5)
        .map(|i| ((a[i] - b[i]) / scale[i]).abs())
        .fold(0.0, f64::max)
}

/// The section states of a run of `strides` gait cycles (interpolated to x = x_FP,L), and
/// whether it fell.
fn sections(config: &ModelConfig, strides: u32) -> (Vec<SectionState>, bool) {
    let mut detector = SectionDetector::default();
    let mut out = Vec::new();
    let outcome = run(
        config,
        ModelKind::Amputee,
        StopRule::Strides(strides),
        10_000_000,
        |s, _| {
            if let Some(z) = detector.update(s) {
                out.push(z);
            }
        },
    )
    .unwrap();
    (out, outcome.fell)
}

/// The original VPP model (no CoP shift, no damper), started away from Table 1's state, finds
/// its way back: a fixed point of the averaged map near Table 1's initial conditions, in both
/// shipped configs (they differ only in the amputee's residual leg).
#[test]
fn vpp_model_converges_near_table1_from_a_perturbed_start() {
    for (name, config) in [("table1", table1()), ("default", default_toml())] {
        let table1_state = vpp_model::periodic::start_of(&config);
        let mut perturbed = config.clone();
        perturbed.initial.y_m += 0.002;
        perturbed.initial.vy_mps += 0.01;
        perturbed.initial.pitch_rate_radps += 0.02;
        let scale = section_scale(&config);
        let start = vpp_model::periodic::start_of(&perturbed);
        let first = stride(&perturbed, ModelKind::Vpp, 100_000).unwrap();
        let start_residual = scaled_distance(&first.section, &start, &scale);
        let fp = find(
            &perturbed,
            ModelKind::Vpp,
            &[],
            &FinderSettings::default(),
            |_| {},
        )
        .unwrap();
        let from_table1 = scaled_distance(&fp.state, &table1_state, &scale);
        let start_from_table1 = scaled_distance(&start, &table1_state, &scale);
        eprintln!(
            "{name}: start residual {start_residual:.2e} -> {:.2e}; fixed point {:?}, {:.1e} from \
             Table 1 (start {:.1e}); eigenvalue moduli {:?}",
            fp.residual_scaled,
            fp.state,
            from_table1,
            start_from_table1,
            fp.eigenvalues.iter().map(|e| e.norm()).collect::<Vec<_>>()
        );
        // Converged to the level of the tick jumps (the VPP map's jumps reach ~1e-3 m/s):
        assert!(
            fp.residual_scaled < 1e-3,
            "{name}: residual {}",
            fp.residual_scaled
        );
        assert!(fp.residual_scaled < 0.1 * start_residual, "{name}");
        // ... near Table 1: within 1 mm in height and 0.01 (Froude units) elsewhere, and much
        // nearer than the start was.
        assert!((fp.state[0] - table1_state[0]).abs() < 1e-3, "{name}");
        assert!(from_table1 < 0.01, "{name}: {from_table1}");
        assert!(from_table1 < 0.5 * start_from_table1, "{name}");
        assert!(fp.parameters.is_empty());
    }
}

/// The amputee twin with the default (analytic) foot: the search moves the foot geometry of
/// Eq. (9), finds an exact periodic orbit of the discrete model (residual < 1e-8 of the
/// state's scale), a saddle without the stabiliser and stable with it.
#[test]
fn twin_with_the_default_foot_has_a_fixed_point_stable_with_the_stabiliser() {
    let fp = twin_gait();
    eprintln!(
        "state {:?}, residual {:.2e}, stride {} ticks, parameters {:?}",
        fp.state, fp.residual_scaled, fp.ticks, fp.parameters
    );
    assert!(fp.tick_exact);
    assert!(fp.residual_scaled < 1e-8, "residual {}", fp.residual_scaled);
    // Every moved parameter stays inside its bounds and moved.
    assert_eq!(fp.parameters.len(), 3);
    for p in &fp.parameters {
        assert!(p.lo <= p.new && p.new <= p.hi, "{p:?}");
        assert!(p.new != p.old, "{p:?}");
    }
    // The speed was held.
    assert_eq!(fp.state[1], default_config().initial.vx_mps);
    let moduli: Vec<f64> = fp.eigenvalues.iter().map(|e| e.norm()).collect();
    eprintln!(
        "without the stabiliser: {moduli:?}, spectral radius {}",
        fp.spectral_radius
    );
    assert!(
        fp.spectral_radius > 1.0,
        "the unstabilised gait is a saddle"
    );
    let st = fp.stabilised.as_ref().expect("the gain was free");
    let moduli: Vec<f64> = st.eigenvalues.iter().map(|e| e.norm()).collect();
    eprintln!(
        "with k_v = {} deg/(m/s): {moduli:?}, spectral radius {}",
        st.gain_deg_per_mps, st.spectral_radius
    );
    assert_eq!(st.eigenvalues.len(), 5);
    assert!(moduli.iter().all(|m| *m < 1.0));
    assert!(st.spectral_radius < 0.95);
    assert!((-60.0..=0.0).contains(&st.gain_deg_per_mps));
    // The written config carries the stabiliser, references at the gait's midstance speeds.
    match fp.config.stabiliser {
        StabiliserConfig::FootPlacement {
            left_midstance_speed_mps,
            right_midstance_speed_mps,
            ..
        } => {
            assert_eq!(left_midstance_speed_mps, fp.state[1]);
            assert_eq!(right_midstance_speed_mps, fp.right_midstance_speed_mps);
        }
        StabiliserConfig::None => panic!("no stabiliser in the config"),
    }
}

/// With its references at the gait's own midstance speeds the stabiliser does not move the
/// gait: the stride from the fixed point is the same with and without it (bitwise here).
#[test]
fn stabiliser_at_its_references_leaves_the_periodic_gait_unchanged() {
    let fp = twin_gait();
    let mut without = fp.config.clone();
    without.stabiliser = StabiliserConfig::None;
    let a = stride(&fp.config, ModelKind::Amputee, 100_000).unwrap();
    let b = stride(&without, ModelKind::Amputee, 100_000).unwrap();
    assert_eq!(a.ticks, b.ticks);
    assert_eq!(a.tick_state, b.tick_state);
    // ... while off the gait it acts: a faster start lands the right leg flatter.
    let mut faster = fp.config.clone();
    faster.initial.vx_mps += 0.02;
    let model = vpp_model::Model::new(&faster, ModelKind::Amputee).unwrap();
    let alpha0 = faster.leg.touchdown_angle_deg.to_radians();
    assert!(model.swing_angle_rad(vpp_model::Leg::Right) < alpha0);
}

/// The config the search returns walks 50 strides, the 50th stride's section state within
/// 1e-6 of the fixed point (it is an exact orbit of the discrete model, the residual leg's
/// state included).
#[test]
fn the_found_gait_walks_50_strides_on_its_cycle() {
    let fp = twin_gait();
    let (states, fell) = sections(&fp.config, 50);
    assert!(!fell);
    assert_eq!(states.len(), 50);
    let worst = states
        .iter()
        .map(|z| {
            (0..5)
                .map(|i| (z[i] - fp.state[i]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let last = states[49];
    let d50 = (0..5)
        .map(|i| (last[i] - fp.state[i]).abs())
        .fold(0.0, f64::max);
    eprintln!("50th stride {d50:.2e} from the fixed point (largest over the 50: {worst:.2e})");
    assert!(d50 < 1e-6, "{d50}");
}

/// A start 0.02 m/s faster returns to the cycle with the stabiliser; without it the same start
/// drifts away: the stabiliser is what holds the gait.
#[test]
fn a_faster_start_returns_with_the_stabiliser_and_drifts_away_without() {
    let fp = twin_gait();
    let scale = section_scale(&fp.config);
    let mut with = fp.config.clone();
    with.initial.vx_mps += 0.02;
    let mut without = with.clone();
    without.stabiliser = StabiliserConfig::None;
    let distances = |c: &ModelConfig| {
        let (states, fell) = sections(c, 100);
        let d: Vec<f64> = states
            .iter()
            .map(|z| scaled_distance(z, &fp.state, &scale))
            .collect();
        (d, fell)
    };
    let (d_with, fell_with) = distances(&with);
    let (d_without, fell_without) = distances(&without);
    // Back on the cycle: within 5e-4 (Froude units: 1.6 mm/s, 0.5 mm) and staying there.
    let tolerance = 5e-4;
    let returned = d_with
        .iter()
        .rposition(|d| *d >= tolerance)
        .map_or(0, |k| k + 1);
    eprintln!(
        "with the stabiliser: distance {:.1e} after stride 1, {:.1e} after 100; within {tolerance:.0e} from stride {} on",
        d_with[0], d_with[99], returned + 1
    );
    eprintln!(
        "without: fell {fell_without}, distance {:.1e} after stride 1, {:.1e} after {} strides",
        d_without[0],
        d_without.last().unwrap(),
        d_without.len()
    );
    assert!(!fell_with);
    assert_eq!(d_with.len(), 100);
    assert!(returned < 60, "returned after {returned} strides");
    assert!(d_with[99] < 0.02 * d_with[0]);
    // Without: falls, or ends further from the cycle than it started.
    assert!(fell_without || *d_without.last().unwrap() > 5.0 * d_without[0]);
}

/// Bounds that exclude a fixed point: the foot geometry kept near the paper's values, where
/// the twin loses energy every stride. The search says so, and names where it stalled.
#[test]
fn bounds_that_exclude_a_fixed_point_are_reported() {
    let e = find(
        &default_config(),
        ModelKind::Amputee,
        &[
            free("cop_shift.heel_length_m", 0.04, 0.05),
            free("cop_shift.forefoot_length_m", 0.12, 0.14),
            free("cop_shift.takeoff_angle_deg", 104.0, 106.0),
        ],
        &FinderSettings::default(),
        |_| {},
    )
    .unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(matches!(e, FindError::NoFixedPoint { .. }), "{e:?}");
    assert!(
        text.starts_with("no fixed point within the bounds"),
        "{text}"
    );
}

/// Bad names and bounds are refused with what would be valid.
#[test]
fn unknown_parameters_and_bad_bounds_are_refused() {
    let e = find(
        &default_config(),
        ModelKind::Amputee,
        &[free("cop_shift.heel_m", 0.0, 0.1)],
        &FinderSettings::default(),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, FindError::UnknownParameter { .. }));
    assert!(
        e.to_string().contains("model.cop_shift.heel_length_m"),
        "{e}"
    );
    let e = find(
        &default_config(),
        ModelKind::Amputee,
        &[free("cop_shift.heel_length_m", 0.1, 0.05)],
        &FinderSettings::default(),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, FindError::BadBounds { .. }), "{e:?}");
    let e = find(
        &default_config(),
        ModelKind::Amputee,
        &[free("cop_shift.heel_length_m", f64::NAN, 0.05)],
        &FinderSettings::default(),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, FindError::BadBounds { .. }), "{e:?}");
}

/// The stabiliser's values are range-checked like every config value.
#[test]
fn stabiliser_values_are_range_checked() {
    let with = |gain: f64, v_l: f64, v_r: f64, max: f64| {
        let mut c = default_config();
        c.stabiliser = StabiliserConfig::FootPlacement {
            speed_gain_deg_per_mps: gain,
            left_midstance_speed_mps: v_l,
            right_midstance_speed_mps: v_r,
            max_angle_change_deg: max,
        };
        c.validate().map_err(|e| e.to_string())
    };
    assert!(with(-20.0, 1.0, 1.0, 10.0).is_ok());
    let e = with(500.0, 1.0, 1.0, 10.0).unwrap_err();
    assert!(
        e.contains("`model.stabiliser.speed_gain_deg_per_mps` = 500"),
        "{e}"
    );
    let e = with(-20.0, 0.0, 1.0, 10.0).unwrap_err();
    assert!(
        e.contains("`model.stabiliser.left_midstance_speed_mps` = 0"),
        "{e}"
    );
    let e = with(-20.0, 1.0, f64::NAN, 10.0).unwrap_err();
    assert!(
        e.contains("`model.stabiliser.right_midstance_speed_mps` = NaN"),
        "{e}"
    );
    // alpha_0 = 75 deg: a change of 20 deg would reach 95 deg.
    let e = with(-20.0, 1.0, 1.0, 20.0).unwrap_err();
    assert!(e.contains("model.stabiliser.max_angle_change_deg"), "{e}");
    let text = "[model.stabiliser]\nkind = \"foot_placement\"\nspeed_gain_deg_per_mps = -20.0\n";
    let parsed: Result<toml::Table, _> = toml::from_str(text);
    let missing: Result<StabiliserConfig, _> =
        parsed.unwrap()["model"]["stabiliser"].clone().try_into();
    assert!(missing.is_err(), "a missing reference speed is refused");
}

/// The residual leg's optional start state is range-checked; absent, the model starts at rest
/// (the stride of the default config is the same with the rest values written out).
#[test]
fn residual_leg_start_values_are_range_checked() {
    let mut c = default_config();
    c.initial.upper_length_m = Some(0.1);
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("`model.initial.upper_length_m` = 0.1"), "{e}");
    let mut c = default_config();
    c.initial.upper_rate_mps = Some(f64::NAN);
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("`model.initial.upper_rate_mps` = NaN"), "{e}");
    let mut at_rest = default_config();
    at_rest.initial.upper_length_m = Some(at_rest.amputated_leg.upper_rest_length_m);
    at_rest.initial.upper_rate_mps = Some(0.0);
    let a = stride(&default_config(), ModelKind::Amputee, 100_000).unwrap();
    let b = stride(&at_rest, ModelKind::Amputee, 100_000).unwrap();
    assert_eq!(a, b);
}
