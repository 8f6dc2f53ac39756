//! Measures the iCub calibration headline (angle/position paper Sec. IV-A, Fig. 6/7): passive
//! Bayesian perception at belief threshold 0.45 — reaction time (taps) and angle/position error —
//! per position class, plus single-tap maximum-likelihood errors, on simulated train/test data.
//!
//! `cargo run --release -p activetouch-sim --example icub_reaction [n_angles] [iterations] [seed]
//! [epsilon]` (defaults: the paper's 72 angles, 10 trials per class, seed 7, the setup's ε).

use activetouch_perception::validation::{
    passive_class_errors, run_validation, LikelihoodTable, ValidationConfig, ValidationMode,
};
use activetouch_perception::HistogramModel;
use activetouch_sim::{generate, EdgeSetup, GenerateOptions, SensorKind, Split};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n_angles: usize = args.first().map_or(Ok(72), |s| s.parse())?;
    let iterations: usize = args.get(1).map_or(Ok(10), |s| s.parse())?;
    let seed: u64 = args.get(2).map_or(Ok(7), |s| s.parse())?;
    let opts = |split| GenerateOptions {
        n_angles: Some(n_angles),
        ..GenerateOptions::new(seed, split)
    };
    let train = generate(SensorKind::IcubEdge, &opts(Split::Train))?;
    let test = generate(SensorKind::IcubEdge, &opts(Split::Test))?;
    // ε: 4th argument, default the paper setup's (`EdgeSetup::histogram_config`).
    let mut config = EdgeSetup::icub_edge().histogram_config();
    if let Some(e) = args.get(3) {
        config.epsilon = e.parse()?;
    }
    let model = HistogramModel::train(&train, &config)?;
    let table = LikelihoodTable::from_model(&model, &test)?;
    let grid = table.grid().clone();
    let (nl, ni) = (grid.n_locations(), grid.n_identities());
    let single = passive_class_errors(&table, None, iterations, seed, 200)?;
    let acc = passive_class_errors(&table, Some(0.45), iterations, seed, 200)?;
    println!("iCub edge, {nl} positions x {ni} angles, {iterations} trials per class");
    println!("pos_mm  1tap_deg 1tap_mm | taps@0.45 deg@0.45 mm@0.45");
    for l in 0..nl {
        let mean = |v: &[f64]| v[l * ni..(l + 1) * ni].iter().sum::<f64>() / ni as f64;
        println!(
            "{:6.1}  {:8.1} {:7.2} | {:9.1} {:8.1} {:7.2}",
            grid.locations_mm()[l],
            mean(&single.mean_angle_error_deg),
            mean(&single.mean_position_error_mm),
            mean(&acc.mean_reaction_time_taps),
            mean(&acc.mean_angle_error_deg),
            mean(&acc.mean_position_error_mm),
        );
    }
    for mode in [ValidationMode::Passive, ValidationMode::Active] {
        let mut cfg = ValidationConfig::new(
            mode,
            vec![0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 0.9, 0.99],
            2000,
            seed,
        );
        cfg.target_location_mm = Some(9.0);
        let r = run_validation(&table, &cfg)?;
        println!("{mode:?} (random start classes):");
        for t in &r.results {
            println!(
                "  p={:.2}: {:5.1} taps  {:5.1} deg  {:5.2} mm  capped {}",
                t.threshold,
                t.mean_reaction_time_taps,
                t.mean_angle_error_deg,
                t.mean_position_error_mm,
                t.capped_trials
            );
        }
    }
    Ok(())
}
