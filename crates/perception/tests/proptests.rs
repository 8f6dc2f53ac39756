//! Property tests of the numerical invariants of the perception core.

use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
use activetouch_perception::validation::{
    run_validation, LikelihoodTable, ValidationConfig, ValidationMode,
};
use activetouch_perception::{
    Belief, ClassGrid, Dataset, HistogramConfig, HistogramModel, Prior, ShiftFill, Tap,
    BATCH_TOLERANCE,
};
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Op {
    Update(Vec<f64>),
    Shift(i64, ShiftFill),
    Temper(f64),
    Prior(f64, f64, f64),
}

fn extreme_loglik(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![
            -50.0..0.0f64,
            Just(f64::NEG_INFINITY),
            Just(-1e300),
            Just(1e300),
            Just(f64::MAX),
            Just(-f64::MAX),
            -1e6..1e6f64,
        ],
        n,
    )
}

fn op(n: usize) -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => extreme_loglik(n).prop_map(Op::Update),
        1 => (-8i64..8, 0..3usize).prop_map(|(d, f)| Op::Shift(
            d,
            [ShiftFill::Replicate, ShiftFill::Uniform, ShiftFill::UniformLocation][f]
        )),
        1 => (0.0..3.0f64).prop_map(Op::Temper),
        1 => (-5.0..10.0f64, -720.0..720.0f64, 1e-6..10.0f64).prop_map(|(r, t, s)| Op::Prior(r, t, s)),
    ]
}

fn assert_normalised(b: &Belief) -> Result<(), TestCaseError> {
    let p = b.probabilities();
    prop_assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0), "{p:?}");
    let s: f64 = p.iter().sum();
    prop_assert!((s - 1.0).abs() < 1e-9, "sum {s}");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn beliefs_stay_normalised_and_finite(ops in prop::collection::vec(op(4 * 3), 1..40)) {
        let grid = ClassGrid::regular(0.0, 1.0, 4, 0.0, 120.0, 3).unwrap();
        let mut b = Belief::uniform(&grid);
        for o in ops {
            match o {
                Op::Update(ll) => b.update(&ll).unwrap(),
                Op::Shift(d, f) => { b.shift_locations(d, f); }
                Op::Temper(a) => b.temper(a).unwrap(),
                Op::Prior(r, t, s) => {
                    let prior = Prior::VisualGaussian { location_mm: r, angle_deg: t, sigma: s }
                        .belief(&grid)
                        .unwrap();
                    b.fuse(&prior).unwrap();
                }
            }
            assert_normalised(&b)?;
            if let Some(d) = b.decide(0.5) {
                prop_assert!(d.probability > 0.5 && d.probability <= 1.0 + 1e-12);
            }
        }
    }

    #[test]
    fn likelihood_updates_stay_normalised(liks in prop::collection::vec(
        prop::collection::vec(prop_oneof![0.0..1.0f64, Just(0.0), Just(1e-300), Just(1e300)], 6), 1..30)) {
        let grid = ClassGrid::locations_only((0..6).map(f64::from).collect()).unwrap();
        let mut b = Belief::uniform(&grid);
        for l in liks {
            b.update_with_likelihood(&l).unwrap();
            assert_normalised(&b)?;
        }
    }

    #[test]
    fn uniform_shift_conserves_kept_mass(w in prop::collection::vec(0.0..1.0f64, 5 * 2), delta in -7i64..7) {
        prop_assume!(w.iter().sum::<f64>() > 1e-6);
        let grid = ClassGrid::regular(0.0, 1.0, 5, 0.0, 180.0, 2).unwrap();
        let old = Belief::from_weights(&grid, w).unwrap();
        let mut b = old.clone();
        let lost = b.shift_locations(delta, ShiftFill::Uniform);
        assert_normalised(&b)?;
        let n_enter = delta.unsigned_abs().min(5) as f64 * 2.0;
        let z = (1.0 - lost) + n_enter / 10.0;
        // every kept class carries its old probability, divided by the same normaliser z
        for l in 0..5i64 {
            let src = l - delta;
            for i in 0..2 {
                let new = b.probabilities()[grid.class_index(l as usize, i)];
                if (0..5).contains(&src) {
                    let o = old.probabilities()[grid.class_index(src as usize, i)];
                    prop_assert!((new * z - o).abs() < 1e-12, "{new} * {z} vs {o}");
                } else {
                    prop_assert!((new * z - 0.1).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn replicate_shift_keeps_edge_values(w in prop::collection::vec(0.01..1.0f64, 6), delta in -4i64..4) {
        let grid = ClassGrid::locations_only((0..6).map(f64::from).collect()).unwrap();
        let old = Belief::from_weights(&grid, w).unwrap();
        let mut b = old.clone();
        b.shift_locations(delta, ShiftFill::Replicate);
        assert_normalised(&b)?;
        let z: f64 = (0..6i64).map(|l| old.probabilities()[(l - delta).clamp(0, 5) as usize]).sum();
        for l in 0..6i64 {
            let o = old.probabilities()[(l - delta).clamp(0, 5) as usize];
            prop_assert!((b.probabilities()[l as usize] * z - o).abs() < 1e-12);
        }
    }

    #[test]
    fn visual_priors_are_normalised(r in -100.0..100.0f64, t in -1000.0..1000.0f64, s in prop_oneof![1e-9..1e-3f64, 1e-3..100.0f64, Just(f64::INFINITY)]) {
        let grid = ClassGrid::regular(-10.0, 1.0, 20, 0.0, 20.0, 18).unwrap();
        let b = Prior::VisualGaussian { location_mm: r, angle_deg: t, sigma: s }.belief(&grid).unwrap();
        assert_normalised(&b)?;
    }

    #[test]
    fn batch_equals_single(seed in 0u64..1000, n_bins in 1usize..40, eps in 1e-6..2.0f64,
                           test_vals in prop::collection::vec(-3.0..3.0f32, 7 * 5 * 3)) {
        let grid = ClassGrid::regular(0.0, 1.0, 3, 0.0, 90.0, 4).unwrap();
        let spec = SyntheticSpec { n_samples: 7, n_dims: 5, taps_per_class: 2, noise: 0.5, seed };
        let train: Dataset = synthetic_dataset(&grid, &spec).unwrap();
        let m = HistogramModel::train(&train, &HistogramConfig { n_bins, epsilon: eps }).unwrap();
        let taps: Vec<Tap> = test_vals.chunks(35).map(|c| Tap::new(7, 5, c.to_vec()).unwrap()).collect();
        let batch = m.log_likelihood_batch(&taps).unwrap();
        let matmul = m.log_likelihood_batch_matmul(&taps).unwrap();
        for (i, t) in taps.iter().enumerate() {
            let single = m.log_likelihood(t).unwrap();
            for c in 0..12 {
                let (a, b, p) = (single[c], batch[i * 12 + c], matmul[i * 12 + c]);
                prop_assert!(a.is_finite() && (a - b).abs() <= BATCH_TOLERANCE, "{a} vs {b}");
                prop_assert!((a - p).abs() <= BATCH_TOLERANCE, "{a} vs matmul {p}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn validation_is_deterministic_per_seed(seed in any::<u64>(), active in prop::bool::ANY,
                                           th in prop::collection::vec(0.05..1.0f64, 1..4)) {
        let grid = ClassGrid::regular(0.0, 1.0, 4, 0.0, 90.0, 4).unwrap();
        let spec = SyntheticSpec { n_samples: 6, n_dims: 4, taps_per_class: 3, noise: 0.7, seed: 3 };
        let d = synthetic_dataset(&grid, &spec).unwrap();
        let m = HistogramModel::train(&d, &HistogramConfig::default()).unwrap();
        let table = LikelihoodTable::from_model(&m, &d).unwrap();
        let mode = if active { ValidationMode::Active } else { ValidationMode::Passive };
        let mut cfg = ValidationConfig::new(mode, th, 50, seed);
        cfg.max_taps = 30;
        let a = run_validation(&table, &cfg).unwrap();
        let b = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap()
            .install(|| run_validation(&table, &cfg).unwrap());
        prop_assert_eq!(a, b);
    }
}
