//! Manipulation paper (TacTip rolling a 40 mm cylinder): Fig. 5 example data, Fig. 6 maximum
//! likelihood location error vs location, Figs. 7 and 9 offline (replay of the simulated test
//! set) tracking of `x_traj(t) = 0.4 t sin(2πt/20)` with α ∈ {1, 0.95, 0} and a 20 mm unknown
//! disturbance at t = 50 s, Figs. 8 and 10 the same online on the physics world (moves of up to
//! ±10 mm, robot position noise).

use crate::common::{self, Effort, BASE_SEED};
use crate::output::{csv, json, Cell};
use crate::plot::{self, Chart, Series, PALETTE};
use crate::report::{Claim, PaperSection};
use crate::ExperimentError;
use activetouch_control::{
    manipulate, BayesPerceiver, ManipulateConfig, ManipulateHooks, ManipulateRun, SineRamp,
    Trajectory,
};
use activetouch_devices::{TapMotion, Tapper};
use activetouch_perception::validation::{passive_class_errors, LikelihoodTable};
use activetouch_perception::{Dataset, HistogramModel};
use activetouch_sim::{RollerSetup, SensorKind, SimRobot, SimSensor, SimWorld};
use std::path::Path;

/// Disturbance of the paper: 20 mm of sweep location at t = 50 s.
pub const DISTURBANCE_MM: f64 = 20.0;
pub const DISTURBANCE_AT_S: f64 = 50.0;
/// Robot x/y placement noise of the online (physics) runs (sd, mm): the world's, not the
/// sensor's, so it is the same for every online run.
pub const ONLINE_ROBOT_NOISE_SD_MM: f64 = 0.1;
/// Tracking tolerance (mm) that counts as "back on the trajectory".
pub const RECOVERY_TOLERANCE_MM: f64 = 3.0;

/// The paper's manipulation settings on a roller grid (trajectory centred on the range).
pub fn config(setup: &RollerSetup, alpha: f64) -> ManipulateConfig {
    let l = setup.grid().locations_mm();
    let centre = (l[0] + l[l.len() - 1]) / 2.0;
    ManipulateConfig {
        policy: Trajectory {
            target: SineRamp::paper(centre),
            max_move_mm: 10.0,
        },
        alpha,
        duration_s: 100.0,
        dt_s: 1.0,
        // Robot x of location 0, so that the sensor starts at the centre location with the
        // cylinder at its home position (in contact the location moves 1:1 with the sensor).
        origin_mm: [
            activetouch_sim::world::CYLINDER_HOME_X_MM
                - activetouch_sim::roller::offset_of_location_mm(centre)
                - centre,
            0.0,
        ],
        start_location_mm: centre,
        keep_contact: true,
    }
}

pub fn motion(setup: &RollerSetup) -> TapMotion {
    TapMotion {
        approach_height_mm: 5.0,
        press_depth_mm: setup.depth_mm(),
        n_samples: setup.n_samples(),
    }
}

/// One manipulation run on a replay (`test = Some`) or physics world, optionally disturbed.
pub fn run_once(
    setup: &RollerSetup,
    model: &HistogramModel,
    test: Option<&Dataset>,
    config: &ManipulateConfig,
    disturbance: Option<(f64, f64)>,
    robot_noise_sd_mm: f64,
    seed: u64,
) -> Result<ManipulateRun, ExperimentError> {
    let world = match test {
        Some(t) => SimWorld::replay_roller(setup.clone(), t.clone(), seed)?,
        None => SimWorld::physics_roller(setup.clone(), seed),
    }
    .with_robot_noise(robot_noise_sd_mm);
    let mut tapper: Tapper<SimRobot, SimSensor> =
        Tapper::new(world.robot(), world.sensor(), motion(setup))?;
    let mut perceiver = BayesPerceiver::new(model.clone());
    let w1 = world.clone();
    let mut truth = move |_: &mut Tapper<SimRobot, SimSensor>| w1.roller_location_mm();
    let mut applied = false;
    let mut disturb = move |t: f64, _: &mut Tapper<SimRobot, SimSensor>| {
        if let Some((at, mm)) = disturbance {
            if !applied && t >= at {
                world.disturb_roller_location_mm(mm);
                applied = true;
            }
        }
    };
    Ok(manipulate(
        &mut tapper,
        &mut perceiver,
        config,
        ManipulateHooks {
            truth: Some(&mut truth),
            disturbance: Some(&mut disturb),
        },
    )?)
}

pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Tactile manipulation with biomimetic active touch (TacTip roller)".into(),
        paper_file: "tactile-manipulation.txt".into(),
        ..Default::default()
    };
    let setup = RollerSetup::tactip_roller();
    crate::examples::fig5(
        dir,
        SensorKind::TactipRoller,
        "manipulation_fig5",
        &mut section,
    )?;
    let trained = common::train_roller(&setup, BASE_SEED)?;
    let table = LikelihoodTable::from_model(&trained.model, &trained.test)?;
    fig6(dir, &table, effort, &mut section)?;
    tracking(
        dir,
        &setup,
        &trained.model,
        Some(&trained.test),
        effort,
        &mut section,
    )?;
    tracking(dir, &setup, &trained.model, None, effort, &mut section)?;
    Ok(section)
}

fn fig6(
    dir: &Path,
    table: &LikelihoodTable,
    effort: Effort,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let grid = table.grid().clone();
    let per_class = (effort.iterations() / grid.n_locations()).max(3);
    let e = passive_class_errors(table, None, per_class, BASE_SEED + 16, 1)?;
    let pts: Vec<(f64, f64)> = grid
        .locations_mm()
        .iter()
        .zip(&e.mean_position_error_mm)
        .map(|(&x, &err)| (x, err))
        .collect();
    json(dir, "manipulation_fig6", &e)?;
    csv(
        dir,
        "manipulation_fig6",
        &["location_mm", "ml_location_error_mm"],
        pts.iter().map(|&(x, err)| vec![Cell::from(x), err.into()]),
    )?;
    plot::chart(
        &dir.join("manipulation_fig6"),
        (800, 450),
        &Chart {
            title: "Fig. 6: maximum-likelihood location error vs location".into(),
            x_label: "location x (mm)".into(),
            y_label: "e_loc(x) (mm)".into(),
            series: vec![Series::line("single tap, ML", pts.clone(), PALETTE[1])],
            ..Default::default()
        },
    )?;
    section.figures.push("manipulation_fig6".into());
    let mean_in = |lo: f64, hi: f64| {
        let v: Vec<f64> = pts
            .iter()
            .filter(|p| p.0 >= lo && p.0 < hi)
            .map(|p| p.1)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let centre = mean_in(5.0, 65.0);
    let ends = (mean_in(0.0, 5.0) + mean_in(65.0, 80.0)) / 2.0;
    section.claims.push(Claim::new(
        "Fig. 6",
        "location error is sub-millimetre in the central contact range (5–65 mm)",
        "≲ 0.5 mm",
        format!("{centre:.2} mm"),
        centre < 1.0,
    ));
    section.claims.push(Claim::new(
        "Fig. 6",
        "U-shaped: large errors at the extremities (x < 5 or > 65 mm)",
        "≳ 5 mm",
        format!("{ends:.1} mm (×{:.0} the centre)", ends / centre),
        ends > 3.0 * centre && ends > 2.0,
    ));
    Ok(())
}

struct Condition {
    alpha: f64,
    disturbed: bool,
}

fn tracking(
    dir: &Path,
    setup: &RollerSetup,
    model: &HistogramModel,
    test: Option<&Dataset>,
    effort: Effort,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let online = test.is_none();
    let (fig_plain, fig_dist) = if online {
        ("Fig. 8", "Fig. 10")
    } else {
        ("Fig. 7", "Fig. 9")
    };
    let prefix = if online {
        "manipulation_online"
    } else {
        "manipulation_offline"
    };
    let noise = if online {
        ONLINE_ROBOT_NOISE_SD_MM
    } else {
        0.0
    };
    let conditions = [
        Condition {
            alpha: 1.0,
            disturbed: false,
        },
        Condition {
            alpha: 0.0,
            disturbed: false,
        },
        Condition {
            alpha: 1.0,
            disturbed: true,
        },
        Condition {
            alpha: 0.95,
            disturbed: true,
        },
        Condition {
            alpha: 0.0,
            disturbed: true,
        },
    ];
    let repeats = effort.online_repeats();
    let mut rows = Vec::new();
    let mut summary = Vec::new();
    let mut plain_charts = Vec::new();
    let mut dist_charts = Vec::new();
    // Per condition: mean tracking error (undisturbed part) and recovery times over repeats.
    let mut stats: Vec<(f64, Vec<Option<f64>>, f64)> = Vec::new();
    for (c, cond) in conditions.iter().enumerate() {
        let mut errs = Vec::new();
        let mut recs = Vec::new();
        let mut late = Vec::new();
        for rep in 0..repeats {
            let seed = BASE_SEED + 100 + 10 * c as u64 + rep as u64 + if online { 1000 } else { 0 };
            let cfg = config(setup, cond.alpha);
            let d = cond.disturbed.then_some((DISTURBANCE_AT_S, DISTURBANCE_MM));
            let run = run_once(setup, model, test, &cfg, d, noise, seed)?;
            let before = run
                .tracking_error_between(0.0, DISTURBANCE_AT_S)
                .unwrap_or(f64::NAN);
            errs.push(if cond.disturbed {
                before
            } else {
                run.summary.mean_tracking_error_mm.unwrap_or(f64::NAN)
            });
            if cond.disturbed {
                recs.push(run.recovery_time_s(DISTURBANCE_AT_S, RECOVERY_TOLERANCE_MM, 5));
                late.push(
                    run.tracking_error_between(DISTURBANCE_AT_S + 30.0, 101.0)
                        .unwrap_or(f64::NAN),
                );
            }
            for s in &run.steps {
                rows.push(vec![
                    Cell::from(cond.alpha),
                    Cell::from(if cond.disturbed { "yes" } else { "no" }),
                    rep.into(),
                    s.t_s.into(),
                    s.target_mm.into(),
                    s.true_mm.into(),
                    s.believed_mm.into(),
                    s.move_classes.into(),
                ]);
            }
            if rep == 0 {
                let chart = Chart {
                    title: format!(
                        "α = {}{}",
                        cond.alpha,
                        if cond.disturbed {
                            ", 20 mm disturbance at 50 s"
                        } else {
                            ""
                        }
                    ),
                    x_label: "time (s)".into(),
                    y_label: "location (mm)".into(),
                    series: vec![
                        Series::line(
                            "target",
                            run.steps.iter().map(|s| (s.t_s, s.target_mm)).collect(),
                            plotters::style::RGBColor(0, 0, 0),
                        ),
                        Series::line(
                            "actual",
                            run.steps
                                .iter()
                                .filter_map(|s| s.true_mm.map(|x| (s.t_s, x)))
                                .collect(),
                            PALETTE[1],
                        ),
                        Series::line(
                            "believed",
                            run.steps.iter().map(|s| (s.t_s, s.believed_mm)).collect(),
                            PALETTE[0],
                        )
                        .dashed(),
                    ],
                    ..Default::default()
                };
                if cond.disturbed {
                    dist_charts.push(chart);
                } else {
                    plain_charts.push(chart);
                }
                summary.push(serde_json::json!({
                    "alpha": cond.alpha, "disturbed": cond.disturbed, "summary": run.summary,
                    "recovery_time_s": if cond.disturbed { run.recovery_time_s(DISTURBANCE_AT_S, RECOVERY_TOLERANCE_MM, 5) } else { None },
                }));
                json(
                    dir,
                    &format!(
                        "{prefix}_alpha{}_{}",
                        cond.alpha,
                        if cond.disturbed { "disturbed" } else { "plain" }
                    ),
                    &run,
                )?;
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        stats.push((mean(&errs), recs, mean(&late)));
    }
    json(dir, prefix, &summary)?;
    csv(
        dir,
        prefix,
        &[
            "alpha",
            "disturbed",
            "repeat",
            "t_s",
            "target_mm",
            "true_mm",
            "believed_mm",
            "move_classes",
        ],
        rows,
    )?;
    let name_plain = format!("{prefix}_{}", if online { "fig8" } else { "fig7" });
    let name_dist = format!("{prefix}_{}", if online { "fig10" } else { "fig9" });
    plot::panels(&dir.join(&name_plain), (1200, 450), 2, &plain_charts)?;
    plot::panels(&dir.join(&name_dist), (1500, 450), 3, &dist_charts)?;
    section.figures.push(name_plain);
    section.figures.push(name_dist);

    let where_ = if online { "online" } else { "offline" };
    let (e1, e0) = (stats[0].0, stats[1].0);
    section.claims.push(Claim::new(
        fig_plain,
        format!("{where_}: recursive Bayes (α = 1) tracks better than maximum likelihood (α = 0)"),
        if online {
            "α=1 ≲ 2 mm deviations; α=0 ∼ 5 mm"
        } else {
            "α=1 near perfect; α=0 sub-mm deviations"
        },
        format!("mean |error| α=1 {e1:.2} mm, α=0 {e0:.2} mm"),
        e1 < e0,
    ));
    let fmt_rec = |r: &[Option<f64>]| {
        r.iter()
            .map(|x| x.map_or("never".to_string(), |v| format!("{v:.0} s")))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let never = |r: &[Option<f64>]| r.iter().all(|x| x.is_none());
    let all_within = |r: &[Option<f64>], lo: f64, hi: f64| {
        r.iter().all(|x| x.is_some_and(|v| v >= lo && v <= hi))
    };
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: α = 1 never recovers from the unknown 20 mm disturbance"),
        "not corrected",
        format!(
            "recovery: {}; late error {:.1} mm",
            fmt_rec(&stats[2].1),
            stats[2].2
        ),
        never(&stats[2].1),
    ));
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: α = 0.95 recovers after a delay"),
        "∼10 s",
        format!("recovery: {}", fmt_rec(&stats[3].1)),
        all_within(&stats[3].1, 2.0, 30.0),
    ));
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: α = 0 recovers at once (within 5 s: the ±10 mm clamp needs ≥ 2 moves for 20 mm)"),
        "immediately",
        format!("recovery: {}", fmt_rec(&stats[4].1)),
        all_within(&stats[4].1, 0.0, 5.0),
    ));
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: accuracy before the disturbance falls as α decreases (1 → 0.95 → 0)"),
        "trade-off",
        format!(
            "{:.2} / {:.2} / {:.2} mm",
            stats[2].0, stats[3].0, stats[4].0
        ),
        stats[2].0 <= stats[3].0 && stats[3].0 <= stats[4].0,
    ));
    Ok(())
}
