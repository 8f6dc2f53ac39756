//! Exploration paper (TacTip edge + Kinect V2 depth vision): exploratory edge servoing around a
//! disk (18 angles × 20 radial classes, p_dec = 2/N_θ, r_fix = 0, exploratory step 3g mm).

use crate::common::{self, Effort, BASE_SEED};
use crate::report::{Claim, PaperSection};
use crate::ExperimentError;
use activetouch_control::{EdgeServo, FollowConfig, FollowRun, RunStatus};
use activetouch_sim::{EdgeSetup, Object, SensorKind};
use std::path::Path;

/// The paper's decision threshold, 2 / N_θ.
pub fn threshold(setup: &EdgeSetup) -> f64 {
    2.0 / setup.grid().n_identities() as f64
}

pub fn follow_config(setup: &EdgeSetup) -> FollowConfig {
    FollowConfig {
        threshold: threshold(setup),
        radial: common::radial_axis(setup),
        ..FollowConfig::default()
    }
}

/// The disk of the experiments (radius, mm).
pub const DISK_RADIUS_MM: f64 = 50.0;

pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Object exploration using vision and active touch (TacTip + Kinect V2)".into(),
        paper_file: "visuo-tactile-exploration.txt".into(),
        ..Default::default()
    };
    let setup = EdgeSetup::tactip_edge();
    crate::examples::fig5(dir, SensorKind::TactipEdge, "exploration_fig5", &mut section)?;
    let trained = common::train_edge(&setup, BASE_SEED)?;
    let disk = Object::disk([0.0, 0.0], DISK_RADIUS_MM)?;
    let _ = effort;
    // Touch-only gain sweep (Fig. 11 top row, Table II "Touch").
    let mut runs: Vec<(f64, FollowRun)> = Vec::new();
    for (k, g) in [0.5, 1.0, 1.5, 2.0].into_iter().enumerate() {
        let run = common::follow_on_physics(
            &setup,
            &trained.model,
            &disk,
            &EdgeServo::paper(g),
            &follow_config(&setup),
            None,
            0.0,
            BASE_SEED + 300 + k as u64,
            None,
        )?;
        runs.push((g, run));
    }
    crate::output::json(dir, "exploration_fig11_touch", &runs.iter().map(|(g, r)| serde_json::json!({"gain": g, "status": r.status, "summary": r.summary})).collect::<Vec<_>>())?;
    let charts: Vec<_> = runs
        .iter()
        .map(|(g, r)| crate::angle_position::trace_chart(&format!("touch, g = {g}"), &disk, r))
        .collect();
    crate::plot::panels(&dir.join("exploration_fig11_touch"), (1600, 450), 4, &charts)?;
    section.figures.push("exploration_fig11_touch".into());
    let status = |g: f64| runs.iter().find(|(x, _)| *x == g).map(|(_, r)| r.status);
    section.claims.push(Claim::new(
        "Fig. 11 / Table II",
        "touch alone completes the contour at g = 1",
        "completes",
        format!("{:?}", status(1.0)).to_lowercase(),
        status(1.0) == Some(RunStatus::Closed),
    ));
    section.claims.push(Claim::new(
        "Fig. 11D / Table II",
        "touch alone gets lost at g = 2",
        "lost after ~10 contacts",
        format!("{:?}", status(2.0)).to_lowercase(),
        status(2.0) == Some(RunStatus::Lost),
    ));
    Ok(section)
}
