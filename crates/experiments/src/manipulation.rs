//! Manipulation paper (TacTip rolling a 40 mm cylinder): Fig. 5 example data, Fig. 6 maximum
//! likelihood location error vs location, Figs. 7 and 9 offline (replay of the simulated test
//! set) tracking of `x_traj(t) = 0.4 t sin(2πt/20)` with α ∈ {1, 0.95, 0} and a 20 mm unknown
//! disturbance at t = 50 s, Figs. 8 and 10 the same online on the physics world (moves of up to
//! ±10 mm, robot position noise). Every tracking condition runs [`tracking_repeats`] independent
//! times (offline on independent test collections, online on independent world seeds), the same
//! collections and seeds for every α, so that the α trade-off before the disturbance is judged
//! by paired differences with 95 % confidence intervals ([`mean_ci95`]) over 10–50 s.

use crate::common::{self, Effort, BASE_SEED};
use crate::output::{csv, json, Cell};
use crate::plot::{self, Chart, Series, PALETTE};
use crate::report::{Claim, PaperSection, Stated};
use crate::ExperimentError;
use activetouch_perception::validation::{passive_class_errors, LikelihoodTable};
use activetouch_perception::{Dataset, HistogramModel};
use activetouch_sim::{generate_roller, GenerateOptions, RollerSetup, SensorKind, Split};
use std::path::Path;

/// Disturbance of the paper: 20 mm of sweep location at t = 50 s.
pub const DISTURBANCE_MM: f64 = 20.0;
pub const DISTURBANCE_AT_S: f64 = 50.0;

pub use activetouch_rig::defaults::manipulation::{
    config, motion, ONLINE_ROBOT_NOISE_SD_MM, RECOVERY_TOLERANCE_MM,
};
/// One manipulation run goes through the rig's simulated path.
pub use activetouch_rig::manipulate::run_once;

pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Tactile manipulation with biomimetic active touch (TacTip roller)".into(),
        paper_file: "tactile-manipulation.txt".into(),
        ..Default::default()
    };
    let setup = RollerSetup::tactip_roller();
    crate::progress::stage("Fig. 5: example taps");
    crate::examples::fig5(
        dir,
        SensorKind::TactipRoller,
        "manipulation_fig5",
        &mut section,
    )?;
    crate::progress::stage("training the roller model");
    let trained = common::train_roller(&setup, BASE_SEED)?;
    let table = LikelihoodTable::from_model(&trained.model, &trained.test)?;
    crate::progress::stage("Fig. 6: perception along the roller");
    fig6(dir, &table, effort, &mut section)?;
    crate::progress::stage("Figs. 7-9: tracking on recorded taps");
    tracking(
        dir,
        &setup,
        &trained.model,
        Some(&trained.test),
        effort,
        &mut section,
    )?;
    crate::progress::stage("tracking on the physics model");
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
    section.number(
        "ML location error in the central range (5–65 mm)",
        "Fig. 6, §IV-B (≲ 0.5 mm)",
        "mm",
        Stated::AtMost,
        0.5,
        centre,
        None,
    );
    section.number(
        "ML location error at the extremities (x < 5, x > 65 mm)",
        "Fig. 6, §IV-B (≳ 5 mm)",
        "mm",
        Stated::AtLeast,
        5.0,
        ends,
        None,
    );
    // The U: each extremity on its own above twice the central range's mean.
    let (left, right) = (mean_in(0.0, 5.0), mean_in(65.0, 80.0));
    section.shape(
        "location error is U-shaped over the range",
        "Fig. 6, §IV-B",
        format!(
            "left end {left:.2} mm, right end {right:.2} mm, centre {centre:.2} mm (each end \
             must exceed 2× the centre)"
        ),
        left > 2.0 * centre && right > 2.0 * centre,
    );
    Ok(())
}

/// Independent runs per condition of Figs. 7–10: offline each uses its own test collection
/// (the replay of one collection is deterministic, so repeats on it would be copies), online
/// its own world seed. The accuracy claims compare α's by paired differences over these runs.
pub fn tracking_repeats(effort: Effort) -> usize {
    if effort.quick {
        8
    } else {
        40
    }
}

/// Start of the "before the disturbance" window (s): the first taps of every α start from the
/// same uniform belief and are identical, so the window starts after this start-up transient.
pub const BEFORE_FROM_S: f64 = 10.0;

/// Two-sided 97.5 % quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

/// Mean and 95 % confidence half-width of the mean (NaN-free inputs; half-width ∞ for n < 2).
pub fn mean_ci95(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::INFINITY);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (m, f64::INFINITY);
    }
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, t975(n - 1) * (var / n as f64).sqrt())
}

struct Condition {
    alpha: f64,
    disturbed: bool,
}

/// Per condition, over the repeats: error before the disturbance (window
/// [`BEFORE_FROM_S`]–50 s; whole run when undisturbed), recovery times, late error.
struct ConditionStats {
    before: Vec<f64>,
    /// Largest |true − target| over the whole run (the paper's "deviations").
    max_dev: Vec<f64>,
    recoveries: Vec<Option<f64>>,
    /// Delays until the estimate is back on the true location ([`activetouch_control::ManipulateRun::realisation_time_s`]).
    realisations: Vec<Option<f64>>,
    late: Vec<f64>,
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
    let repeats = tracking_repeats(effort);
    // Trajectories of the first few repeats go to the CSV (the rest only to the accuracy CSV).
    let logged_repeats = effort.online_repeats();
    // Offline: repeat 0 replays the test set of the figures, repeat r > 0 an independent test
    // collection; every α runs on the same collections and world seeds (paired comparison).
    let tests: Vec<Option<Dataset>> = match test {
        Some(t) => {
            let mut v = vec![Some(t.clone())];
            for rep in 1..repeats {
                let options = GenerateOptions::new(BASE_SEED + 7000 + rep as u64, Split::Test);
                v.push(Some(generate_roller(setup, &options)?));
            }
            v
        }
        None => vec![None; repeats],
    };
    let mut rows = Vec::new();
    let mut acc_rows = Vec::new();
    let mut summary = Vec::new();
    let mut plain_charts = Vec::new();
    let mut dist_charts = Vec::new();
    let mut stats: Vec<ConditionStats> = Vec::new();
    for cond in conditions.iter() {
        let mut st = ConditionStats {
            before: Vec::new(),
            max_dev: Vec::new(),
            recoveries: Vec::new(),
            realisations: Vec::new(),
            late: Vec::new(),
        };
        for (rep, test_r) in tests.iter().enumerate() {
            let seed = BASE_SEED + 100 + rep as u64 + if online { 1000 } else { 0 };
            let cfg = config(setup, cond.alpha);
            let d = cond.disturbed.then_some((DISTURBANCE_AT_S, DISTURBANCE_MM));
            let run = run_once(setup, model, test_r.as_ref(), &cfg, d, noise, seed)?;
            let err = if cond.disturbed {
                run.tracking_error_between(BEFORE_FROM_S, DISTURBANCE_AT_S)
            } else {
                run.summary.mean_tracking_error_mm
            }
            .unwrap_or(f64::NAN);
            st.before.push(err);
            st.max_dev.push(
                run.steps
                    .iter()
                    .filter_map(|s| s.true_mm.map(|x| (x - s.target_mm).abs()))
                    .fold(f64::NAN, f64::max),
            );
            let recovery = cond
                .disturbed
                .then(|| run.recovery_time_s(DISTURBANCE_AT_S, RECOVERY_TOLERANCE_MM, 5))
                .flatten();
            if cond.disturbed {
                st.recoveries.push(recovery);
                st.realisations.push(run.realisation_time_s(
                    DISTURBANCE_AT_S,
                    RECOVERY_TOLERANCE_MM,
                    5,
                ));
                st.late.push(
                    run.tracking_error_between(DISTURBANCE_AT_S + 30.0, 101.0)
                        .unwrap_or(f64::NAN),
                );
            }
            acc_rows.push(vec![
                Cell::from(cond.alpha),
                Cell::from(if cond.disturbed { "yes" } else { "no" }),
                rep.into(),
                Cell::from(if cond.disturbed { "10-50" } else { "0-100" }),
                err.into(),
                recovery.unwrap_or(f64::NAN).into(),
            ]);
            if rep < logged_repeats {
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
                    "recovery_time_s": recovery,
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
        stats.push(st);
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
    csv(
        dir,
        &format!("{prefix}_accuracy"),
        &[
            "alpha",
            "disturbed",
            "repeat",
            "window_s",
            "mean_abs_error_mm",
            "recovery_time_s",
        ],
        acc_rows,
    )?;
    let name_plain = format!("{prefix}_{}", if online { "fig8" } else { "fig7" });
    let name_dist = format!("{prefix}_{}", if online { "fig10" } else { "fig9" });
    plot::panels(&dir.join(&name_plain), (1200, 450), 2, &plain_charts)?;
    plot::panels(&dir.join(&name_dist), (1500, 450), 3, &dist_charts)?;
    section.figures.push(name_plain);
    section.figures.push(name_dist);

    let where_ = if online { "online" } else { "offline" };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let (e1, e0) = (mean(&stats[0].before), mean(&stats[1].before));
    section.claims.push(Claim::new(
        fig_plain,
        format!("{where_}: recursive Bayes (α = 1) tracks better than maximum likelihood (α = 0)"),
        if online {
            "α=1 ≲ 2 mm deviations; α=0 ∼ 5 mm"
        } else {
            "α=1 near perfect; α=0 sub-mm deviations"
        },
        format!("mean |error| over {repeats} runs: α=1 {e1:.2} mm, α=0 {e0:.2} mm"),
        e1 < e0,
    ));
    let fmt_rec = |r: &[Option<f64>]| {
        let t: Vec<f64> = r.iter().flatten().copied().collect();
        let never = r.len() - t.len();
        if t.is_empty() {
            return format!("never ({never}/{} runs)", r.len());
        }
        let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut out = if hi - lo < 0.5 {
            format!("{lo:.0} s in every run")
        } else {
            format!("{:.1} s mean ({lo:.0}–{hi:.0} s)", mean(&t))
        };
        if never > 0 {
            out.push_str(&format!(", never in {never}/{} runs", r.len()));
        }
        out
    };
    let se = |v: &[f64]| mean_ci95(v).1 / t975(v.len().saturating_sub(1));
    // "Deviations" of α = 0 (sub-mm offline, ∼ 5 mm online, over the entire trajectory) are
    // read as the typical deviation, the mean |true − target| of each run; the "couple of
    // small deviations ≲ 2 mm" of α = 1 online as the largest one.
    if online {
        section.number(
            "online α = 1: largest deviation from the trajectory",
            "Fig. 8A, §IV-C (≲ 2 mm)",
            "mm",
            Stated::AtMost,
            2.0,
            mean(&stats[0].max_dev),
            Some(se(&stats[0].max_dev)),
        );
        section.number(
            "online α = 0: deviation from the trajectory (mean |error|)",
            "Fig. 8B, §IV-C (∼ 5 mm)",
            "mm",
            Stated::Value,
            5.0,
            e0,
            Some(se(&stats[1].before)),
        );
    } else {
        section.number(
            "offline α = 0: deviation from the trajectory (mean |error|)",
            "Fig. 7B, §IV-C (sub-mm)",
            "mm",
            Stated::AtMost,
            1.0,
            e0,
            Some(se(&stats[1].before)),
        );
    }
    // "took ∼10 sec to realize the location had shifted, then corrects onto the target
    // trajectory" (Fig. 9B), "corrected after a delay of ∼10 sec" (Fig. 10B), Sec. IV-D: the
    // delay is the time until the estimate is back on the true location; the correction that
    // follows takes two more moves (20 mm at ≤ 10 mm per move), counted in the recovery claims.
    let realised_095: Vec<f64> = stats[3].realisations.iter().flatten().copied().collect();
    section.number(
        format!(
            "{where_} α = 0.95: delay until the loop realizes the 20 mm disturbance (estimate \
             within {RECOVERY_TOLERANCE_MM} mm of the truth; {} of {} runs)",
            realised_095.len(),
            stats[3].realisations.len()
        ),
        if online {
            "Fig. 10B, §IV-D (∼ 10 s)"
        } else {
            "Fig. 9B, §IV-D (∼ 10 s)"
        },
        "s",
        Stated::Value,
        10.0,
        mean(&realised_095),
        Some(se(&realised_095)),
    );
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
            fmt_rec(&stats[2].recoveries),
            mean(&stats[2].late)
        ),
        never(&stats[2].recoveries),
    ));
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: α = 0.95 recovers after a delay"),
        "∼10 s",
        format!(
            "realized after {}; recovery: {}",
            fmt_rec(&stats[3].realisations),
            fmt_rec(&stats[3].recoveries)
        ),
        all_within(&stats[3].recoveries, 2.0, 30.0),
    ));
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: α = 0 recovers at once (within 5 s: the ±10 mm clamp needs ≥ 2 moves for 20 mm)"),
        "immediately",
        format!("recovery: {}", fmt_rec(&stats[4].recoveries)),
        all_within(&stats[4].recoveries, 0.0, 5.0),
    ));
    // Paired differences over the same collections / seeds: e(0.95) − e(1) and e(0) − e(0.95).
    let diff = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
    let (m1, _) = mean_ci95(&stats[2].before);
    let (m095, _) = mean_ci95(&stats[3].before);
    let (m0, _) = mean_ci95(&stats[4].before);
    let (d1, c1) = mean_ci95(&diff(&stats[3].before, &stats[2].before));
    let (d0, c0) = mean_ci95(&diff(&stats[4].before, &stats[3].before));
    // α = 0 must be worse than α = 0.95 beyond the CI; α = 1 must not be worse than α = 0.95
    // beyond the CI. When 1 vs 0.95 is not resolved the row says so.
    // Both steps of the trade-off must be resolved: α = 0.95 worse than α = 1 and α = 0 worse
    // than α = 0.95, each beyond its 95 % confidence interval (a null result does not hold).
    let resolved_1 = d1 - c1 > 0.0;
    let holds = d0 - c0 > 0.0 && resolved_1;
    section.claims.push(Claim::new(
        fig_dist,
        format!("{where_}: accuracy before the disturbance falls as α decreases (1 → 0.95 → 0)"),
        "trade-off",
        format!(
            "{BEFORE_FROM_S:.0}–{DISTURBANCE_AT_S:.0} s, {repeats} paired runs: {m1:.2} / {m095:.2} / {m0:.2} mm; \
             0.95 − 1: {d1:+.3} ± {c1:.3} mm{}; 0 − 0.95: {d0:+.3} ± {c0:.3} mm (95 % CI)",
            if resolved_1 {
                ""
            } else {
                " (α = 0.95 vs α = 1 not resolved: both within ~2 location classes)"
            }
        ),
        holds,
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_interval_of_a_mean() {
        // n = 4, mean 2.5, sd = 1.2910: half-width t(3) · sd / 2 = 3.182 · 0.6455.
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0, 4.0]);
        assert!((m - 2.5).abs() < 1e-12);
        assert!((h - 3.182 * 1.290_994_4 / 2.0).abs() < 1e-6);
        assert_eq!(mean_ci95(&[5.0, 5.0, 5.0]), (5.0, 0.0));
        assert!(mean_ci95(&[1.0]).1.is_infinite());
        assert!(mean_ci95(&[]).0.is_nan());
        // The quantile falls monotonically towards the normal 1.96.
        assert!((1..200).all(|df| t975(df) >= t975(df + 1) && t975(df) > 1.96));
    }
}
