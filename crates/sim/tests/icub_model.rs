//! The angle/position paper's measurement model on the simulated iCub fingertip: eq. 1 has no
//! regularising count, and with the setup's vanishing ε (`EdgeSetup::histogram_config`) active
//! decisions at the contour-following threshold 0.8 (Fig. 8) take a handful of taps, several
//! times fewer than with the exploration/manipulation papers' ε = 0.01, at the same accuracy.
//! On a 24-angle (15°) grid for debug speed; the 72-angle numbers are in docs/simulation.md.

use activetouch_perception::validation::{
    run_validation, LikelihoodTable, ValidationConfig, ValidationMode,
};
use activetouch_perception::{HistogramConfig, HistogramModel, DEFAULT_EPSILON};
use activetouch_sim::setup::ICUB_EPSILON;
use activetouch_sim::{generate, EdgeSetup, GenerateOptions, SensorKind, Split};

#[test]
fn icub_setup_uses_a_vanishing_epsilon_and_the_tactip_keeps_the_default() {
    let icub = EdgeSetup::icub_edge().histogram_config();
    assert_eq!(icub.epsilon, ICUB_EPSILON);
    // Negligible against one count of a 500-value class histogram.
    assert!(icub.epsilon < 1e-6);
    assert_eq!(icub.n_bins, HistogramConfig::default().n_bins);
    assert_eq!(
        EdgeSetup::tactip_edge().histogram_config().epsilon,
        DEFAULT_EPSILON
    );
}

#[test]
fn icub_active_decisions_at_0_8_take_a_handful_of_taps_with_the_paper_model() {
    let opts = |split| GenerateOptions {
        n_angles: Some(24),
        ..GenerateOptions::new(11, split)
    };
    let train = generate(SensorKind::IcubEdge, &opts(Split::Train)).unwrap();
    let test = generate(SensorKind::IcubEdge, &opts(Split::Test)).unwrap();
    let run = |config: &HistogramConfig| {
        let model = HistogramModel::train(&train, config).unwrap();
        let table = LikelihoodTable::from_model(&model, &test).unwrap();
        let mut cfg = ValidationConfig::new(ValidationMode::Active, vec![0.8], 400, 3);
        cfg.target_location_mm = Some(9.0);
        run_validation(&table, &cfg).unwrap().results[0].clone()
    };
    let paper = run(&EdgeSetup::icub_edge().histogram_config());
    let regularised = run(&HistogramConfig::default());
    eprintln!(
        "icub active p=0.8: eps {ICUB_EPSILON:e}: {:.1} taps {:.1}°; eps 0.01: {:.1} taps {:.1}°",
        paper.mean_reaction_time_taps,
        paper.mean_angle_error_deg,
        regularised.mean_reaction_time_taps,
        regularised.mean_angle_error_deg
    );
    assert!(
        paper.mean_reaction_time_taps <= 7.0,
        "{} taps",
        paper.mean_reaction_time_taps
    );
    assert!(paper.mean_reaction_time_taps * 1.5 < regularised.mean_reaction_time_taps);
    // Accuracy stays at the level of the paper's active result (3.3° over 5° classes; 15° here).
    assert!(
        paper.mean_angle_error_deg < 8.0,
        "{}°",
        paper.mean_angle_error_deg
    );
    assert!(paper.mean_position_error_mm < 0.5);
}
