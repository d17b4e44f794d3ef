//! The finder on a caller's return map (`vpp_model::periodic::find_on`): a map taken later in a
//! run, whose strides report where they began (as the HiL's between its first and second left
//! midstance). On a linear toy map the search finds the lead-in start that lands on the cycle,
//! the cycle's state, and the cycle map's eigenvalues (`J_end J_begin^-1`), with no tick-locked
//! stage.

use vpp_model::periodic::{
    find_on, section_scale, start_of, FindError, FinderSettings, FreeParameter, MapStart,
    MapStride, Progress, ReturnMap, SectionState, Stride, StrideError,
};
use vpp_model::{default_config, ModelConfig, ModelKind};

/// Lead-in: the first midstance is the start moved by `offset`; the cycle map is
/// `w' = fixed + B (w - fixed)` with `B` block-diagonal (a complex pair and three reals).
struct Toy {
    fixed: SectionState,
    offset: SectionState,
    calls: usize,
}

const PAIR: (f64, f64) = (0.3, 0.4); // eigenvalues 0.3 +- 0.4i, modulus 0.5
const REAL: [f64; 3] = [-0.7, 0.2, 0.9];

impl Toy {
    fn cycle_map(&self, w: &SectionState) -> SectionState {
        let d: [f64; 5] = core::array::from_fn(|i| w[i] - self.fixed[i]);
        let (a, b) = PAIR;
        let e = [
            a * d[0] - b * d[1],
            b * d[0] + a * d[1],
            REAL[0] * d[2],
            REAL[1] * d[3],
            REAL[2] * d[4],
        ];
        core::array::from_fn(|i| self.fixed[i] + e[i])
    }
}

impl ReturnMap for Toy {
    fn strides(&mut self, configs: &[ModelConfig]) -> Vec<Result<MapStride, StrideError>> {
        self.calls += 1;
        configs
            .iter()
            .map(|c| {
                let z = start_of(c);
                let begin: SectionState = core::array::from_fn(|i| z[i] + self.offset[i]);
                let end = self.cycle_map(&begin);
                Ok(MapStride {
                    from: Some(MapStart {
                        section: begin,
                        upper_leg: (0.84, 0.0),
                    }),
                    stride: Stride {
                        section: end,
                        tick_state: end,
                        tick_offset_m: 0.0,
                        ticks: 4600,
                        right_midstance_speed_mps: Some(end[1]),
                        upper_leg: (0.84, 0.0),
                    },
                })
            })
            .collect()
    }

    fn tick_locked(&self) -> bool {
        false
    }
}

fn toy() -> (ModelConfig, Toy) {
    let config = default_config();
    let z0 = start_of(&config);
    let fixed: SectionState = [z0[0] - 0.004, z0[1] + 0.03, 0.05, 0.01, -0.1];
    let offset = [0.002, -0.02, 0.03, -0.005, 0.05];
    (
        config,
        Toy {
            fixed,
            offset,
            calls: 0,
        },
    )
}

fn speed_free() -> Vec<FreeParameter> {
    vec![FreeParameter {
        key: "model.initial.vx_mps".into(),
        lo: 0.5,
        hi: 1.5,
    }]
}

/// The start found is the lead-in to the cycle (`fixed - offset`), the state reported is the
/// cycle's, the residual falls to rounding, and the eigenvalues are those of the cycle map.
#[test]
fn a_map_later_in_a_run_finds_the_lead_in_and_the_cycle() {
    let (config, mut map) = toy();
    let mut residuals = Vec::new();
    let fp = find_on(
        &mut map,
        &config,
        ModelKind::Amputee,
        &speed_free(),
        &FinderSettings::default(),
        |p| {
            if let Progress::Averaged { residual, .. } = p {
                residuals.push(*residual);
            }
        },
    )
    .unwrap();
    assert!(!fp.tick_exact);
    assert_eq!(fp.iterations.1, 0, "no tick-locked stage on this map");
    // Stage 1 stops below 1 % of the handover residual (3e-5, Froude units); B - I has
    // singular values down to 0.1, so the state is within 3e-4 of the cycle.
    let scale = section_scale(&config);
    for (i, s) in scale.iter().enumerate() {
        let off = (fp.state[i] - map.fixed[i]) / s;
        assert!(off.abs() < 3e-4, "{i}: {off:e} {:?}", fp.state);
        let lead_in = map.fixed[i] - map.offset[i];
        assert!(
            ((fp.start[i] - lead_in) / s).abs() < 3e-4,
            "{i}: {:?}",
            fp.start
        );
    }
    assert!(fp.residual_scaled < 3e-5, "{}", fp.residual_scaled);
    assert!(residuals.last().is_some_and(|&r| r < 3e-5), "{residuals:?}");
    // Far from both at the search's start.
    let z0 = start_of(&config);
    assert!((0..5).any(|i| ((z0[i] - map.fixed[i]) / scale[i]).abs() > 1e-2));
    let mut moduli: Vec<f64> = fp.eigenvalues.iter().map(|e| e.norm()).collect();
    moduli.sort_by(f64::total_cmp);
    let want = [0.2, 0.5, 0.5, 0.7, 0.9];
    for (m, w) in moduli.iter().zip(want) {
        assert!((m - w).abs() < 1e-6, "{moduli:?}");
    }
    assert!((fp.spectral_radius - 0.9).abs() < 1e-6);
    // The written config starts at the lead-in.
    let start = start_of(&fp.config);
    assert!((0..5).all(|i| (start[i] - fp.start[i]).abs() < 1e-12));
    // Evaluations came in batches: the slope fits' points at once.
    assert!(
        map.calls < fp.strides,
        "{} batches, {} strides",
        map.calls,
        fp.strides
    );
}

/// A map that cannot walk from the start is the start's failure, with the map's own words.
#[test]
fn a_map_that_does_not_walk_is_start_fails_with_its_reason() {
    struct Stops;
    impl ReturnMap for Stops {
        fn strides(&mut self, configs: &[ModelConfig]) -> Vec<Result<MapStride, StrideError>> {
            configs
                .iter()
                .map(|_| {
                    Err(StrideError::Ended {
                        why: "the HiL walked 0 of the 2 strides the map needs".into(),
                    })
                })
                .collect()
        }
        fn tick_locked(&self) -> bool {
            false
        }
    }
    let e = find_on(
        &mut Stops,
        &default_config(),
        ModelKind::Amputee,
        &[],
        &FinderSettings::default(),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(
        e,
        FindError::StartFails(StrideError::Ended { .. })
    ));
    assert!(
        e.to_string()
            .contains("does not walk a stride: the HiL walked 0 of the 2"),
        "{e}"
    );
}
