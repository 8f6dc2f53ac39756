//! Behaviour of the model, beliefs, priors, accumulator and validation on synthetic data.

use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
use activetouch_perception::validation::{
    passive_class_errors, run_validation, LikelihoodTable, ValidationConfig, ValidationMode,
};
use activetouch_perception::{
    Belief, ClassGrid, EvidenceAccumulator, HistogramConfig, HistogramModel, Prior, ShiftFill,
    BATCH_TOLERANCE,
};

fn spec(seed: u64, noise: f64) -> SyntheticSpec {
    SyntheticSpec {
        n_samples: 10,
        n_dims: 6,
        taps_per_class: 4,
        noise,
        seed,
    }
}

/// The 6 × 12 grid, a model trained on seed 1 and test data of seed 2, both with `noise`.
fn trained(noise: f64) -> (ClassGrid, HistogramModel, activetouch_perception::Dataset) {
    let grid = ClassGrid::regular(0.0, 1.0, 6, 0.0, 30.0, 12).unwrap();
    let train = synthetic_dataset(&grid, &spec(1, noise)).unwrap();
    let test = synthetic_dataset(&grid, &spec(2, noise)).unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    (grid, m, test)
}

#[test]
fn batch_equals_single_tap() {
    let (grid, m, test) = trained(0.3);
    let batch = m.log_likelihood_batch(test.taps()).unwrap();
    for (i, tap) in test.taps().iter().enumerate() {
        let single = m.log_likelihood(tap).unwrap();
        for (a, b) in single.iter().zip(&batch[i * grid.n_classes()..]) {
            assert!((a - b).abs() <= BATCH_TOLERANCE, "tap {i}: {a} vs {b}");
        }
    }
}

#[test]
fn batch_into_a_reused_buffer_equals_a_fresh_batch() {
    let (_, m, test) = trained(0.3);
    let fresh = m.log_likelihood_batch(test.taps()).unwrap();
    // whatever the buffer held before is overwritten, twice in a row
    let mut out = vec![f64::NAN; fresh.len()];
    for _ in 0..2 {
        m.log_likelihood_batch_into(test.taps(), &mut out).unwrap();
        assert_eq!(out, fresh);
        out.fill(-1.0e300);
    }
    let mut short = vec![0.0; fresh.len() - 1];
    let e = m
        .log_likelihood_batch_into(test.taps(), &mut short)
        .unwrap_err()
        .to_string();
    assert!(e.contains("entries") && e.contains("classes"), "{e}");
}

#[test]
fn true_class_usually_wins_and_accumulation_helps() {
    let (_, m, test) = trained(0.6);
    let table = LikelihoodTable::from_model(&m, &test).unwrap();
    let single = passive_class_errors(&table, None, 20, 7, 50).unwrap();
    let accumulated = passive_class_errors(&table, Some(0.95), 20, 7, 50).unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&single.mean_angle_error_deg) < 45.0);
    assert!(
        mean(&accumulated.mean_angle_error_deg) < mean(&single.mean_angle_error_deg),
        "accumulation should reduce the angle error"
    );
    assert!(mean(&accumulated.mean_reaction_time_taps) > 1.0);
    assert!(single.mean_reaction_time_taps.iter().all(|&r| r == 1.0));
}

#[test]
fn active_beats_passive_when_the_centre_is_best() {
    // Make the centre of the location range the most informative: noise grows with distance.
    let grid = ClassGrid::regular(0.0, 1.0, 9, 0.0, 45.0, 8).unwrap();
    let mk = |seed| {
        let mut d = vec![];
        for l in 0..9 {
            let noise = 0.15 + 0.35 * (l as f64 - 4.0).abs();
            let g = ClassGrid::regular(l as f64, 1.0, 1, 0.0, 45.0, 8).unwrap();
            d.push((
                l,
                synthetic_dataset(&g, &spec(seed + l as u64, noise)).unwrap(),
            ));
        }
        let (mut taps, mut loc, mut id) = (vec![], vec![], vec![]);
        for (l, ds) in d {
            for i in 0..ds.len() {
                taps.push(ds.taps()[i].clone());
                loc.push(l);
                id.push(ds.identity_index()[i]);
            }
        }
        activetouch_perception::Dataset::new(grid.clone(), taps, loc, id, Default::default())
            .unwrap()
    };
    let (train, test) = (mk(10), mk(100));
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let table = LikelihoodTable::from_model(&m, &test).unwrap();
    let mut cfg = ValidationConfig::new(ValidationMode::Passive, vec![0.6], 400, 3);
    let passive = run_validation(&table, &cfg).unwrap();
    cfg.mode = ValidationMode::Active;
    let active = run_validation(&table, &cfg).unwrap();
    assert_eq!(active.target_location_mm, Some(4.0));
    let (p, a) = (&passive.results[0], &active.results[0]);
    assert!(
        a.mean_angle_error_deg < p.mean_angle_error_deg,
        "active {a:?} vs passive {p:?}"
    );
}

#[test]
fn validation_is_deterministic_across_thread_counts() {
    let grid = ClassGrid::regular(0.0, 1.0, 5, 0.0, 60.0, 6).unwrap();
    let train = synthetic_dataset(&grid, &spec(1, 0.8)).unwrap();
    let test = synthetic_dataset(&grid, &spec(2, 0.8)).unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let table = LikelihoodTable::from_model(&m, &test).unwrap();
    let cfg = ValidationConfig::new(ValidationMode::Active, vec![0.3, 0.9, 1.0], 300, 11);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_validation(&table, &cfg).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(3));
    // threshold 1.0 can never be exceeded: every trial hits the safeguard
    assert_eq!(one.results[2].capped_trials, 300);
    assert_eq!(one.results[2].mean_reaction_time_taps, cfg.max_taps as f64);
    let other = run_validation(
        &table,
        &ValidationConfig {
            seed: 12,
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_ne!(one, other);
}

#[test]
fn thresholds_share_trajectories_but_each_equals_its_own_run() {
    let grid = ClassGrid::regular(0.0, 1.0, 5, 0.0, 60.0, 6).unwrap();
    let train = synthetic_dataset(&grid, &spec(1, 0.8)).unwrap();
    let test = synthetic_dataset(&grid, &spec(2, 0.8)).unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let table = LikelihoodTable::from_model(&m, &test).unwrap();
    for mode in [ValidationMode::Passive, ValidationMode::Active] {
        // unsorted, with a duplicate: results come back in the caller's order
        let thresholds = vec![0.9, 0.3, 0.99, 0.3, 0.6];
        let mut cfg = ValidationConfig::new(mode, thresholds.clone(), 200, 5);
        cfg.max_taps = 25;
        let all = run_validation(&table, &cfg).unwrap();
        for (i, &th) in thresholds.iter().enumerate() {
            let alone = run_validation(
                &table,
                &ValidationConfig {
                    thresholds: vec![th],
                    ..cfg.clone()
                },
            )
            .unwrap();
            assert_eq!(all.results[i], alone.results[0], "{mode:?} threshold {th}");
        }
        // common random numbers: reaction time cannot decrease with the threshold
        let r = |th: f64| {
            all.results
                .iter()
                .find(|t| t.threshold == th)
                .unwrap()
                .mean_reaction_time_taps
        };
        assert!(r(0.3) <= r(0.6) && r(0.6) <= r(0.9) && r(0.9) <= r(0.99));
        assert!(r(0.3) < r(0.99), "{all:?}");
    }
}

#[test]
fn validation_rejects_bad_arguments() {
    let grid = ClassGrid::regular(0.0, 1.0, 2, 0.0, 90.0, 2).unwrap();
    let d = synthetic_dataset(&grid, &spec(1, 0.3)).unwrap();
    let m = HistogramModel::train(&d, &HistogramConfig::default()).unwrap();
    let table = LikelihoodTable::from_model(&m, &d).unwrap();
    for t in [0.0, -0.1, 1.01, f64::NAN] {
        let e = run_validation(
            &table,
            &ValidationConfig::new(ValidationMode::Passive, vec![t], 5, 1),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("outside (0, 1]"), "{e}");
    }
}

#[test]
fn accumulator_reports_reaction_time_and_decision() {
    let grid = ClassGrid::regular(0.0, 1.0, 4, 0.0, 90.0, 4).unwrap();
    let d = synthetic_dataset(&grid, &spec(5, 0.2)).unwrap();
    let m = HistogramModel::train(&d, &HistogramConfig::default()).unwrap();
    let mut acc = EvidenceAccumulator::new(grid.clone(), Prior::Uniform, 0.99).unwrap();
    let taps = d.indices_of_class(2, 1).to_vec();
    let mut decided = None;
    for k in 0..50 {
        let step = acc
            .observe_tap(&m, &d.taps()[taps[k % taps.len()]])
            .unwrap();
        if let Some(dec) = step.decision {
            decided = Some((step.taps, dec));
            break;
        }
    }
    let (rt, dec) = decided.expect("low-noise data must reach 0.99");
    assert_eq!(acc.taps(), rt);
    assert_eq!((dec.location, dec.identity), (2, 1));
    assert!(dec.probability > 0.99);
}

#[test]
fn visual_prior_peaks_at_its_centre_with_wrapped_angles() {
    let grid = ClassGrid::regular(0.0, 1.0, 20, 0.0, 20.0, 18).unwrap();
    let b = Prior::VisualGaussian {
        location_mm: 7.0,
        angle_deg: 355.0,
        sigma: 0.05,
    }
    .belief(&grid)
    .unwrap();
    assert_eq!(b.map(), (7, 0));
    let p = b.probabilities();
    // 340° is 15° from 355°, 20° is 25° away: the wrapped distance decides
    assert!(p[grid.class_index(7, 17)] > p[grid.class_index(7, 1)]);
    assert!(Prior::VisualGaussian {
        location_mm: 0.0,
        angle_deg: 0.0,
        sigma: 0.0
    }
    .belief(&grid)
    .is_err());
}

#[test]
fn shifts_follow_equation_6_and_10() {
    let grid = ClassGrid::locations_only(vec![0.0, 1.0, 2.0, 3.0]).unwrap();
    let b0 = Belief::from_weights(&grid, vec![0.1, 0.2, 0.3, 0.4]).unwrap();
    let mut b = b0.clone();
    let lost = b.shift_locations(1, ShiftFill::Replicate);
    assert!((lost - 0.4).abs() < 1e-12);
    let want = [0.1, 0.1, 0.2, 0.3];
    for (p, w) in b.probabilities().iter().zip(want) {
        assert!((p - w / 0.7).abs() < 1e-12);
    }
    let mut b = b0.clone();
    b.shift_locations(-2, ShiftFill::Uniform);
    let want = [0.3, 0.4, 0.25, 0.25];
    for (p, w) in b.probabilities().iter().zip(want) {
        assert!((p - w / 1.2).abs() < 1e-12, "{:?}", b.probabilities());
    }
    // uniform over location, identity marginal kept: 2 locations × 2 identities
    let grid = ClassGrid::new(vec![0.0, 1.0], vec![0.0, 90.0]).unwrap();
    let mut b = Belief::from_weights(&grid, vec![0.6, 0.1, 0.2, 0.1]).unwrap();
    let lost = b.shift_locations(1, ShiftFill::UniformLocation);
    assert!((lost - 0.3).abs() < 1e-12);
    // entering row = marginal (0.8, 0.2) / 2; kept row = (0.6, 0.1); total 1.2
    let want = [0.4, 0.1, 0.6, 0.1];
    for (p, w) in b.probabilities().iter().zip(want) {
        assert!((p - w / 1.2).abs() < 1e-12, "{:?}", b.probabilities());
    }
}

#[test]
fn temper_interpolates_between_flat_and_posterior() {
    let grid = ClassGrid::locations_only(vec![0.0, 1.0, 2.0]).unwrap();
    let b0 = Belief::from_weights(&grid, vec![0.7, 0.2, 0.1]).unwrap();
    let mut flat = b0.clone();
    flat.temper(0.0).unwrap();
    assert!(flat
        .probabilities()
        .iter()
        .all(|&p| (p - 1.0 / 3.0).abs() < 1e-12));
    let mut same = b0.clone();
    same.temper(1.0).unwrap();
    assert_eq!(same, b0);
    let mut half = b0.clone();
    half.temper(0.5).unwrap();
    let s: f64 = [0.7f64, 0.2, 0.1].iter().map(|p| p.sqrt()).sum();
    assert!((half.probabilities()[0] - 0.7f64.sqrt() / s).abs() < 1e-12);
    assert!(half.temper(-1.0).is_err());
}

/// A model file written before the evaluation tables moved into per-level plans loads and
/// saves to the same bytes, and training on the same data writes them again.
#[test]
fn model_files_are_unchanged_byte_for_byte() {
    use activetouch_perception::synthetic::synthetic_contact_dataset;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/model_format_v1.athm"
    );
    let bytes = std::fs::read(path).unwrap();
    let loaded = HistogramModel::from_bytes(&bytes).unwrap();
    assert_eq!(loaded.to_bytes().unwrap(), bytes);
    let grid = ClassGrid::regular(-2.0, 1.0, 5, 0.0, 30.0, 3).unwrap();
    let spec = SyntheticSpec {
        n_samples: 12,
        n_dims: 9,
        taps_per_class: 3,
        noise: 0.05,
        seed: 19,
    };
    let data = synthetic_contact_dataset(&grid, &spec).unwrap();
    let config = HistogramConfig {
        n_bins: 40,
        epsilon: 0.01,
    };
    let trained = HistogramModel::train(&data, &config).unwrap();
    assert_eq!(trained.to_bytes().unwrap(), bytes);
    let tap = &data.taps()[7];
    assert_eq!(
        loaded.log_likelihood(tap).unwrap(),
        trained.log_likelihood(tap).unwrap()
    );
}
