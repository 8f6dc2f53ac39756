//! Calibration checks (docs/simulation.md): passive single-tap maximum-likelihood perception on the
//! simulated data is neither perfect nor chance, and best where the papers found it (TacTip and
//! iCub: near the edge / centre of the range; roller: U-shaped, sub-mm in the centre, several
//! mm at the ends — manipulation paper Fig. 6). Uses the perception crate's `HistogramModel`
//! (eqs. 3, 7) via `common`, on moderate grids so that debug test runs stay quick.

mod common;

use activetouch_sim::{generate, GenerateOptions, SensorKind, Split};

fn options(
    seed: u64,
    split: Split,
    n_angles: Option<usize>,
    repeats: Option<usize>,
) -> GenerateOptions {
    GenerateOptions {
        n_angles,
        repeats,
        ..GenerateOptions::new(seed, split)
    }
}

fn mean_over(locs: &[f64], e: &[(f64, f64)], keep: impl Fn(f64) -> bool) -> (f64, f64) {
    let sel: Vec<&(f64, f64)> = locs
        .iter()
        .zip(e)
        .filter(|(x, _)| keep(**x))
        .map(|(_, e)| e)
        .collect();
    let n = sel.len() as f64;
    (
        sel.iter().map(|e| e.0).sum::<f64>() / n,
        sel.iter().map(|e| e.1).sum::<f64>() / n,
    )
}

#[test]
fn tactip_edge_single_tap_is_best_near_the_edge() {
    let kind = SensorKind::TactipEdge;
    let train = generate(kind, &options(1, Split::Train, None, Some(4))).unwrap();
    let test = generate(kind, &options(1, Split::Test, None, Some(2))).unwrap();
    let e = common::errors_by_location(&train, &test);
    let locs = test.grid().locations_mm();
    let (centre_loc, centre_ang) = mean_over(locs, &e, |r| r.abs() <= 2.0);
    let (_, ends_ang) = mean_over(locs, &e, |r| r <= -8.0 || r >= 8.0);
    eprintln!("tactip-edge centre: {centre_loc:.2} mm {centre_ang:.1}°, ends {ends_ang:.1}°");
    // Chance for the angle is 90°, for location ~6.7 mm.
    assert!(
        centre_ang > 1.0 && centre_ang < 25.0,
        "centre angle error {centre_ang}"
    );
    assert!(
        centre_loc > 0.1 && centre_loc < 2.0,
        "centre location error {centre_loc}"
    );
    assert!(
        ends_ang > 2.5 * centre_ang,
        "ends {ends_ang} vs centre {centre_ang}"
    );
}

/// iCub (angle/position paper Fig. 6/7): single taps are best at the centre class 9 mm, imperfect
/// there and at chance at the ends; passive decisions at belief threshold 0.45 at the centre take
/// a few taps (the paper: ~5 taps, 3.7°). On a 24-angle (15°) grid for debug speed; the full
/// 72-angle numbers come from `examples/icub_reaction.rs` (docs/simulation.md).
#[test]
fn icub_edge_single_tap_is_best_near_the_centre_and_decisions_take_a_few_taps() {
    use activetouch_perception::validation::{passive_class_errors, LikelihoodTable};
    use activetouch_perception::{HistogramConfig, HistogramModel};
    let kind = SensorKind::IcubEdge;
    let train = generate(kind, &options(2, Split::Train, Some(24), None)).unwrap();
    let test = generate(kind, &options(2, Split::Test, Some(24), None)).unwrap();
    let e = common::errors_by_location(&train, &test);
    let locs = test.grid().locations_mm();
    let (centre_loc, centre_ang) = mean_over(locs, &e, |x| (7.0..=10.0).contains(&x));
    let (_, ends_ang) = mean_over(locs, &e, |x| x <= 2.0 || x >= 15.0);
    eprintln!("icub-edge centre: {centre_loc:.2} mm {centre_ang:.1}°, ends {ends_ang:.1}°");
    assert!(
        centre_ang > 1.0 && centre_ang < 15.0,
        "centre angle error {centre_ang}"
    );
    assert!(
        centre_loc > 0.05 && centre_loc < 1.5,
        "centre location error {centre_loc}"
    );
    assert!(
        ends_ang > 5.0 * centre_ang,
        "ends {ends_ang} vs centre {centre_ang}"
    );

    let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let table = LikelihoodTable::from_model(&model, &test).unwrap();
    let acc = passive_class_errors(&table, Some(0.45), 4, 2, 100).unwrap();
    let ni = test.grid().n_identities();
    let at = |l: usize, v: &[f64]| v[l * ni..(l + 1) * ni].iter().sum::<f64>() / ni as f64;
    let centre = test.grid().nearest_location(9.0);
    let (taps, err) = (
        at(centre, &acc.mean_reaction_time_taps),
        at(centre, &acc.mean_angle_error_deg),
    );
    let (air_taps, air_err) = (
        at(0, &acc.mean_reaction_time_taps),
        at(0, &acc.mean_angle_error_deg),
    );
    eprintln!(
        "icub-edge passive p=0.45: centre {taps:.1} taps ({err:.1}°), free space {air_taps:.1} taps ({air_err:.1}°)"
    );
    assert!((2.0..=8.0).contains(&taps), "{taps} taps at the centre");
    assert!(err < 8.0, "{err}° at the centre");
    assert!(air_taps > 2.0 * taps && air_err > 5.0 * err);
}

#[test]
fn roller_location_error_is_u_shaped() {
    let kind = SensorKind::TactipRoller;
    let train = generate(kind, &options(3, Split::Train, None, None)).unwrap();
    let test = generate(kind, &options(3, Split::Test, None, None)).unwrap();
    let e = common::errors_by_location(&train, &test);
    let locs = test.grid().locations_mm();
    // The paper's central contact range: the cylinder is rolled with ≥ 1 mm indentation.
    let (centre, _) = mean_over(locs, &e, |x| (5.0..65.0).contains(&x));
    let (low, _) = mean_over(locs, &e, |x| x < 5.0);
    let (high, _) = mean_over(locs, &e, |x| x > 65.0);
    eprintln!("roller: centre {centre:.2} mm, x<5 {low:.1} mm, x>65 {high:.1} mm");
    assert!(centre > 0.02 && centre < 1.0, "central error {centre}");
    assert!(low > 5.0 && high > 5.0, "end errors {low}, {high}");
}

/// Reaction time (exploration paper, Sec. III-B): with p_dec = 2/N_θ the paper decides after
/// ~3 taps at the edge. Passive recursive Bayes (eqs. 1–3) over the full 20 × 18 grid with
/// test taps drawn at one class: a few taps on the edge, many more in free space.
#[test]
fn tactip_edge_decisions_at_two_over_n_take_a_few_taps_on_the_edge() {
    use activetouch_perception::{HistogramConfig, HistogramModel};
    use rand::Rng;
    let kind = SensorKind::TactipEdge;
    let train = generate(kind, &options(4, Split::Train, None, None)).unwrap();
    let test = generate(kind, &options(4, Split::Test, None, Some(3))).unwrap();
    let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let grid = test.grid();
    let loglik: Vec<Vec<f64>> = test
        .taps()
        .iter()
        .map(|t| model.log_likelihood(t).unwrap())
        .collect();
    let mut rng = activetouch_sim::rng::stream(4, 0, 0, 0);
    let mut run = |l: usize| {
        let (mut taps, mut err, mut n) = (0.0, 0.0, 0.0);
        for i in 0..grid.n_identities() {
            for _ in 0..6 {
                let mut logp = vec![0.0f64; grid.n_classes()];
                for t in 1..=40 {
                    let members = test.indices_of_class(l, i);
                    let k = members[rng.random_range(0..members.len())];
                    logp.iter_mut().zip(&loglik[k]).for_each(|(p, v)| *p += v);
                    let max = logp.iter().cloned().fold(f64::MIN, f64::max);
                    let mut marginal = vec![0.0; grid.n_identities()];
                    let z: f64 = logp.iter().map(|v| (v - max).exp()).sum();
                    for (c, v) in logp.iter().enumerate() {
                        marginal[grid.class_labels(c).1] += (v - max).exp() / z;
                    }
                    let (best, p) = marginal.iter().enumerate().fold((0, 0.0), |b, (j, &v)| {
                        if v > b.1 {
                            (j, v)
                        } else {
                            b
                        }
                    });
                    if p > 2.0 / grid.n_identities() as f64 || t == 40 {
                        taps += t as f64;
                        err += activetouch_perception::wrap_angle_deg(
                            grid.identities_deg()[best] - grid.identities_deg()[i],
                        )
                        .abs();
                        n += 1.0;
                        break;
                    }
                }
            }
        }
        (taps / n, err / n)
    };
    let (edge_taps, edge_err) = run(10); // r = 0
    let (air_taps, _) = run(0); // r = -10 mm, free space
    eprintln!(
        "p_dec = 2/18: edge {edge_taps:.1} taps ({edge_err:.1}°), free space {air_taps:.1} taps"
    );
    assert!(
        (2.0..=6.0).contains(&edge_taps),
        "{edge_taps} taps at the edge"
    );
    assert!(edge_err < 10.0, "{edge_err}° at the edge");
    assert!(
        air_taps > 3.0 * edge_taps,
        "free space {air_taps} vs edge {edge_taps}"
    );
}
