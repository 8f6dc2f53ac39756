//! Angle/position paper (iCub fingertip): Fig. 5 example taps, Fig. 6 passive error over the
//! 72 × 18 class ring, Fig. 7 passive vs active perception against threshold and reaction time
//! (Monte Carlo on the simulated test set), Fig. 8 online contour following of a 2 cm circle,
//! a 4 cm circle and the asymmetric object (tape dispenser) on the physics world.

use crate::common::{self, Effort, BASE_SEED};
use crate::output::{csv, json, Cell};
use crate::plot::{self, Chart, Ring, Series, PALETTE};
use crate::report::{Claim, PaperSection, Stated};
use crate::ExperimentError;
use activetouch_control::{FollowRun, RunStatus};
use activetouch_perception::validation::{
    passive_class_errors, run_validation, LikelihoodTable, ThresholdResult, ValidationConfig,
    ValidationMode, ValidationResult,
};
use activetouch_rig::SimFollow;
use activetouch_sim::{EdgeSetup, Object, SensorKind};
use std::path::Path;

/// The paper's thresholds 0.05, 0.10, …, 0.95, 0.999.
pub fn thresholds() -> Vec<f64> {
    let mut t: Vec<f64> = (1..=19).map(|k| k as f64 * 0.05).collect();
    t.push(0.999);
    t
}

pub use activetouch_rig::defaults::angle_position::{
    follow_config, follow_policy, FOLLOW_STEP_MM, FOLLOW_THRESHOLD,
};

/// Runs every figure of the paper into `dir`.
pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Active Bayesian perception for angle and position (iCub fingertip)".into(),
        paper_file: "active-angle-position-perception.txt".into(),
        ..Default::default()
    };
    let setup = EdgeSetup::icub_edge();
    crate::progress::stage("Fig. 5: example taps");
    crate::examples::fig5(
        dir,
        SensorKind::IcubEdge,
        "angle_position_fig5",
        &mut section,
    )?;
    crate::progress::stage("training the iCub edge model");
    let trained = common::train_edge(&setup, BASE_SEED)?;
    section.notes.push(format!(
        "Measurement model: eq. 1 histograms ({} bins) with a vanishing regularising count \
         ε = {:e} (eq. 1 has none; see docs/simulation.md, \"iCub measurement model\").",
        trained.model.n_bins(),
        trained.model.epsilon()
    ));
    let table = LikelihoodTable::from_model(&trained.model, &trained.test)?;
    crate::progress::stage("Fig. 6: passive perception by class");
    fig6(dir, &table, effort, &mut section)?;
    crate::progress::stage("Fig. 7: active vs passive perception");
    fig7(dir, &table, effort, &mut section)?;
    crate::progress::stage("Fig. 8: contour following");
    fig8(dir, &setup, &trained.model, effort, &mut section)?;
    Ok(section)
}

fn fig6(
    dir: &Path,
    table: &LikelihoodTable,
    effort: Effort,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let grid = table.grid().clone();
    let per_class = (effort.iterations() / grid.n_classes()).max(2);
    let errors = passive_class_errors(table, Some(0.45), per_class, BASE_SEED + 6, 200)?;
    let (n_loc, n_id) = (grid.n_locations(), grid.n_identities());
    let ring: Vec<Vec<f64>> = (0..n_loc)
        .map(|l| {
            (0..n_id)
                .map(|i| errors.mean_angle_error_deg[l * n_id + i])
                .collect()
        })
        .collect();
    let by_location: Vec<(f64, f64, f64)> = (0..n_loc)
        .map(|l| {
            let a = ring[l].iter().sum::<f64>() / n_id as f64;
            let p = (0..n_id)
                .map(|i| errors.mean_position_error_mm[l * n_id + i])
                .sum::<f64>()
                / n_id as f64;
            (grid.locations_mm()[l], a, p)
        })
        .collect();
    let taps_at = |loc_mm: f64| {
        let l = grid.nearest_location(loc_mm);
        (0..n_id)
            .map(|i| errors.mean_reaction_time_taps[l * n_id + i])
            .sum::<f64>()
            / n_id as f64
    };
    json(dir, "angle_position_fig6", &errors)?;
    csv(
        dir,
        "angle_position_fig6",
        &[
            "location_mm",
            "mean_angle_error_deg",
            "mean_position_error_mm",
        ],
        by_location
            .iter()
            .map(|&(l, a, p)| vec![Cell::from(l), a.into(), p.into()]),
    )?;
    let max = ring.iter().flatten().cloned().fold(0.0, f64::max).min(90.0);
    plot::render(
        &dir.join("angle_position_fig6_ring"),
        (600, 640),
        &Ring {
            title: "Fig. 6 (top): passive angle error per class (threshold 0.45)",
            angles_deg: grid.identities_deg(),
            values: &ring,
            max_value: max,
        },
    )?;
    plot::chart(
        &dir.join("angle_position_fig6"),
        (800, 450),
        &Chart {
            title: "Fig. 6 (bottom): passive angle error averaged over angles".into(),
            x_label: "position class (mm)".into(),
            y_label: "mean angle error (deg)".into(),
            series: vec![Series::line(
                "passive, threshold 0.45",
                by_location.iter().map(|&(l, a, _)| (l, a)).collect(),
                PALETTE[0],
            )],
            ..Default::default()
        },
    )?;
    section.figures.push("angle_position_fig6".into());
    section.figures.push("angle_position_fig6_ring".into());
    let best = by_location
        .iter()
        .cloned()
        .fold((f64::NAN, f64::INFINITY, 0.0), |b, x| {
            if x.1 < b.1 {
                x
            } else {
                b
            }
        });
    let centre = 9.0;
    section.claims.push(Claim::new(
        "Fig. 6",
        "passive perception is best at the sensor's centre",
        "best at the 9 mm class",
        format!(
            "best at {:.0} mm ({:.1}°, {:.1} taps; 9 mm: {:.1}°, {:.1} taps)",
            best.0,
            best.1,
            taps_at(best.0),
            by_location[grid.nearest_location(centre)].1,
            taps_at(centre)
        ),
        (best.0 - centre).abs() <= 1.0,
    ));
    section.claims.push(Claim::new(
        "Fig. 6",
        "smallest passive angle error (per position, threshold 0.45)",
        "3.7° (≈ 5 taps)",
        format!("{:.1}° ({:.1} taps)", best.1, taps_at(best.0)),
        best.1 <= 3.7 * 2.0,
    ));
    section.number(
        "passive: position class with the smallest angle error",
        "Fig. 6, §III-B",
        "mm",
        Stated::Value,
        9.0,
        best.0,
        None,
    );
    section.number(
        "passive: smallest angle error (threshold 0.45)",
        "Fig. 6, §III-B",
        "°",
        Stated::Value,
        3.7,
        best.1,
        None,
    );
    section.number(
        "passive: reaction time at that error (threshold 0.45)",
        "Fig. 6, §III-B",
        "taps",
        Stated::Value,
        5.0,
        taps_at(best.0),
        None,
    );
    Ok(())
}

/// Where an error-vs-reaction-time curve of Fig. 7C/D saturates.
///
/// The paper (§III-C) reads Figs. 7C/D as "decisions at around 4–6 taps give the minimum
/// classification error": the active error falls with the reaction time and then stays flat.
/// The argmin of a flat, Monte-Carlo-noisy curve is not that statement (it can sit anywhere
/// on the plateau), so the claim is checked with the **smallest mean reaction time whose error
/// is within `tolerance` of the curve's minimum** over the thresholds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Saturation {
    /// Threshold at the saturation point.
    pub threshold: f64,
    /// Mean reaction time there (taps).
    pub reaction_time_taps: f64,
    /// Mean error there (deg or mm).
    pub error: f64,
    /// Minimum error over all thresholds (the argmin of the curve).
    pub min_error: f64,
    /// Threshold and reaction time of that minimum.
    pub min_threshold: f64,
    pub min_reaction_time_taps: f64,
    /// The tolerance used (same unit as the error).
    pub tolerance: f64,
}

/// The saturation point of `error` over `results` (see [`Saturation`]); `None` if no threshold
/// has a finite error and reaction time.
pub fn saturation(
    results: &[ThresholdResult],
    error: impl Fn(&ThresholdResult) -> f64,
    tolerance: f64,
) -> Option<Saturation> {
    let points: Vec<(f64, f64, f64)> = results
        .iter()
        .map(|r| (r.threshold, r.mean_reaction_time_taps, error(r)))
        .filter(|p| p.1.is_finite() && p.2.is_finite())
        .collect();
    let min = points.iter().copied().min_by(|a, b| a.2.total_cmp(&b.2))?;
    let sat = points
        .iter()
        .copied()
        .filter(|p| p.2 <= min.2 + tolerance)
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(Saturation {
        threshold: sat.0,
        reaction_time_taps: sat.1,
        error: sat.2,
        min_error: min.2,
        min_threshold: min.0,
        min_reaction_time_taps: min.1,
        tolerance,
    })
}

/// A threshold as the paper writes it (0.05, 0.8, 0.999), free of float noise.
fn fmt_threshold(t: f64) -> String {
    format!("{}", (t * 1000.0).round() / 1000.0)
}

/// The smallest mean error over the thresholds: (error, threshold, reaction time, standard
/// error of that mean).
fn best(result: &ValidationResult, angle: bool) -> (f64, f64, f64, f64) {
    result
        .results
        .iter()
        .map(|r| {
            let [se_a, se_p, _] = r.standard_errors();
            let (e, se) = if angle {
                (r.mean_angle_error_deg, se_a)
            } else {
                (r.mean_position_error_mm, se_p)
            };
            (e, r.threshold, r.mean_reaction_time_taps, se)
        })
        .fold((f64::INFINITY, 0.0, 0.0, f64::NAN), |b, x| {
            if x.0 < b.0 {
                x
            } else {
                b
            }
        })
}

/// Ratio a / b of two independent means and its standard error (first-order propagation).
fn ratio_se(a: f64, se_a: f64, b: f64, se_b: f64) -> (f64, f64) {
    let r = a / b;
    (
        r,
        r.abs() * ((se_a / a).powi(2) + (se_b / b).powi(2)).sqrt(),
    )
}

/// The band an improvement factor of the paper is checked against: within a factor 2 of the
/// paper's value either way, widened by two of our standard errors.
fn factor_band(paper: f64, se: f64) -> (f64, f64) {
    (paper / 2.0 - 2.0 * se, paper * 2.0 + 2.0 * se)
}

fn fig7(
    dir: &Path,
    table: &LikelihoodTable,
    effort: Effort,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let mut results = Vec::new();
    for mode in [ValidationMode::Passive, ValidationMode::Active] {
        let mut config =
            ValidationConfig::new(mode, thresholds(), effort.iterations(), BASE_SEED + 7);
        config.target_location_mm = Some(9.0);
        results.push(run_validation(table, &config)?);
    }
    let (passive, active) = (&results[0], &results[1]);
    json(dir, "angle_position_fig7", &results)?;
    csv(
        dir,
        "angle_position_fig7",
        &[
            "mode",
            "threshold",
            "mean_angle_error_deg",
            "mean_position_error_mm",
            "mean_reaction_time_taps",
            "capped_trials",
            "se_angle_error_deg",
            "se_position_error_mm",
            "se_reaction_time_taps",
        ],
        results.iter().flat_map(|r| {
            r.results.iter().map(move |t| {
                let [angle_se, position_se, taps_se] = t.standard_errors();
                vec![
                    Cell::from(format!("{:?}", r.mode).to_lowercase()),
                    t.threshold.into(),
                    t.mean_angle_error_deg.into(),
                    t.mean_position_error_mm.into(),
                    t.mean_reaction_time_taps.into(),
                    t.capped_trials.into(),
                    angle_se.into(),
                    position_se.into(),
                    taps_se.into(),
                ]
            })
        }),
    )?;
    // Tolerance of the saturation point: two standard errors of a difference of two of the
    // curve's means near its minimum, i.e. 2·√2 times the minimum's Monte Carlo standard error —
    // the earliest point not distinguishable from the minimum.
    let (_, _, _, se_min_angle) = best(active, true);
    let (_, _, _, se_min_position) = best(active, false);
    let angle_tol = 2.0 * std::f64::consts::SQRT_2 * se_min_angle;
    let position_tol = 2.0 * std::f64::consts::SQRT_2 * se_min_position;
    let sat_angle = saturation(&active.results, |r| r.mean_angle_error_deg, angle_tol);
    let sat_position = saturation(&active.results, |r| r.mean_position_error_mm, position_tol);
    let mut charts = fig7_panels(
        ["A", "B", "C", "D"],
        &[
            ErrorCurve::line("passive", &passive.results, PALETTE[0]),
            ErrorCurve::line("active", &active.results, PALETTE[1]),
        ],
    );
    // Mark where the active curves saturate (the Fig. 7C/D claim).
    for (chart, sat) in charts[2..].iter_mut().zip([sat_angle, sat_position]) {
        if let Some(sat) = sat {
            chart.series.push(
                Series::line(
                    format!("active saturation ({:.1} taps)", sat.reaction_time_taps),
                    vec![(sat.reaction_time_taps, sat.error)],
                    PALETTE[3],
                )
                .markers(),
            );
        }
    }
    plot::panels(&dir.join("angle_position_fig7"), (1100, 800), 2, &charts)?;
    section.figures.push("angle_position_fig7".into());

    let (pa, _, _, pa_se) = best(passive, true);
    let (aa, _, _, aa_se) = best(active, true);
    let (pp, _, _, pp_se) = best(passive, false);
    let (ap, _, _, ap_se) = best(active, false);
    let (fa, fa_se) = ratio_se(pa, pa_se, aa, aa_se);
    let (fp, fp_se) = ratio_se(pp, pp_se, ap, ap_se);
    let (paper_fa, paper_fp) = (12.2 / 3.3, 0.8 / 0.2);
    let band_a = factor_band(paper_fa, fa_se);
    let band_p = factor_band(paper_fp, fp_se);
    section.claims.push(Claim::new(
        "Fig. 7A",
        format!(
            "active beats passive angle perception by the paper's factor (best over thresholds; \
             accepted: ×{:.2}–×{:.2}, the paper's ×{paper_fa:.1} within 2× ± 2 SE)",
            band_a.0, band_a.1
        ),
        "12.2° → 3.3° (×3.7)",
        format!("{pa:.1}° → {aa:.1}° (×{fa:.1} ± {fa_se:.2})"),
        (band_a.0..=band_a.1).contains(&fa),
    ));
    section.claims.push(Claim::new(
        "Fig. 7B",
        format!(
            "active beats passive position perception by the paper's factor (accepted: \
             ×{:.2}–×{:.2}, the paper's ×{paper_fp:.0} within 2× ± 2 SE)",
            band_p.0, band_p.1
        ),
        "0.8 mm → 0.2 mm (×4)",
        format!("{pp:.2} mm → {ap:.2} mm (×{fp:.1} ± {fp_se:.2})"),
        (band_p.0..=band_p.1).contains(&fp),
    ));
    let src_ab = "Fig. 7A/B, §III-C";
    section.number(
        "passive: best angle error",
        src_ab,
        "°",
        Stated::Value,
        12.2,
        pa,
        Some(pa_se),
    );
    section.number(
        "active: best angle error",
        src_ab,
        "°",
        Stated::Value,
        3.3,
        aa,
        Some(aa_se),
    );
    section.number(
        "passive: best position error",
        src_ab,
        "mm",
        Stated::Value,
        0.8,
        pp,
        Some(pp_se),
    );
    section.number(
        "active: best position error",
        src_ab,
        "mm",
        Stated::Value,
        0.2,
        ap,
        Some(ap_se),
    );
    section.number(
        "active/passive improvement, angle (12.2 / 3.3)",
        src_ab,
        "×",
        Stated::Value,
        paper_fa,
        fa,
        Some(fa_se),
    );
    section.number(
        "active/passive improvement, position (0.8 / 0.2)",
        src_ab,
        "×",
        Stated::Value,
        paper_fp,
        fp,
        Some(fp_se),
    );
    // Fig. 7C/D: the reaction time rises with the threshold (the curves' x-axis ordering).
    for (name, r) in [("passive", passive), ("active", active)] {
        let first = r.results.first();
        let last = r.results.last();
        let (rises, text) = match (first, last) {
            (Some(f), Some(l)) => {
                let [_, _, se_f] = f.standard_errors();
                let [_, _, se_l] = l.standard_errors();
                let margin = 2.0 * (se_f.powi(2) + se_l.powi(2)).sqrt();
                let steps_up = r
                    .results
                    .windows(2)
                    .filter(|w| {
                        let [_, _, s0] = w[0].standard_errors();
                        let [_, _, s1] = w[1].standard_errors();
                        w[1].mean_reaction_time_taps
                            >= w[0].mean_reaction_time_taps - 2.0 * (s0 * s0 + s1 * s1).sqrt()
                    })
                    .count();
                let rise = l.mean_reaction_time_taps - f.mean_reaction_time_taps;
                (
                    rise > margin && steps_up == r.results.len() - 1,
                    format!(
                        "{:.1} → {:.1} taps from threshold {} to {} (rise {rise:.1} > 2 SE = \
                         {margin:.2}); {steps_up} of {} steps not falling by more than 2 SE",
                        f.mean_reaction_time_taps,
                        l.mean_reaction_time_taps,
                        fmt_threshold(f.threshold),
                        fmt_threshold(l.threshold),
                        r.results.len() - 1
                    ),
                )
            }
            _ => (false, "no results".to_string()),
        };
        section.shape(
            &format!("{name}: reaction time rises with the belief threshold"),
            "Fig. 7C/D, §III-C",
            text,
            rises,
        );
    }
    json(
        dir,
        "angle_position_fig7_saturation",
        &serde_json::json!({"angle": sat_angle, "position": sat_position}),
    )?;
    // The paper's 4–6 taps within 25 %.
    let sat_band = 4.0 / 1.25..=6.0 * 1.25;
    let (ours, holds) = match (sat_angle, sat_position) {
        (Some(a), Some(p)) => (
            format!(
                "angle: {:.1} taps ({:.2}° at threshold {}; argmin {:.2}° at {:.1} taps, threshold {}); \
                 position: {:.1} taps ({:.3} mm at {}; argmin {:.3} mm at {:.1} taps, threshold {})",
                a.reaction_time_taps,
                a.error,
                fmt_threshold(a.threshold),
                a.min_error,
                a.min_reaction_time_taps,
                fmt_threshold(a.min_threshold),
                p.reaction_time_taps,
                p.error,
                fmt_threshold(p.threshold),
                p.min_error,
                p.min_reaction_time_taps,
                fmt_threshold(p.min_threshold),
            ),
            sat_band.contains(&a.reaction_time_taps) && sat_band.contains(&p.reaction_time_taps),
        ),
        _ => ("no finite active results".to_string(), false),
    };
    if let (Some(a), Some(p)) = (sat_angle, sat_position) {
        // "decisions at around 4-6 taps give the minimum classification error": a range.
        let src = "Fig. 7C/D, §III-C";
        let stated = Stated::Range {
            low: 4.0,
            high: 6.0,
        };
        section.number(
            "active: angle error saturates after (taps)",
            src,
            "taps",
            stated,
            5.0,
            a.reaction_time_taps,
            None,
        );
        section.number(
            "active: position error saturates after (taps)",
            src,
            "taps",
            stated,
            5.0,
            p.reaction_time_taps,
            None,
        );
    }
    section.claims.push(Claim::new(
        "Fig. 7C/D",
        format!(
            "the active error saturates after about 4–6 taps (smallest reaction time within \
             {angle_tol:.2}° / {position_tol:.3} mm, 2√2 Monte Carlo standard errors, of the \
             minimum error; accepted: 3.2–7.5 taps, the paper's 4–6 within 25 %)"
        ),
        "4–6 taps",
        ours,
        holds,
    ));
    Ok(())
}

fn fig8(
    dir: &Path,
    setup: &EdgeSetup,
    model: &activetouch_perception::HistogramModel,
    effort: Effort,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let objects = vec![
        ("2 cm circle", Object::disk([0.0, 0.0], 10.0)?),
        ("4 cm circle", Object::disk([0.0, 0.0], 20.0)?),
        (
            "asymmetric object (tape dispenser)",
            Object::tape_dispenser([0.0, 0.0], 0.0)?,
        ),
    ];
    let policy = follow_policy();
    let config = follow_config(setup);
    let mut runs: Vec<(String, FollowRun)> = Vec::new();
    for (k, (name, object)) in objects.iter().enumerate() {
        let run = SimFollow::new(
            setup,
            model,
            object,
            &policy,
            &config,
            BASE_SEED + 80 + k as u64,
        )
        .run(None)?;
        runs.push((name.to_string(), run));
    }
    let _ = effort;
    let summaries: Vec<_> = runs
        .iter()
        .map(|(n, r)| serde_json::json!({"object": n, "status": r.status, "reason": r.reason, "summary": r.summary}))
        .collect();
    json(dir, "angle_position_fig8", &summaries)?;
    for (k, (_, r)) in runs.iter().enumerate() {
        json(dir, &format!("angle_position_fig8_run{k}"), r)?;
    }
    csv(
        dir,
        "angle_position_fig8",
        &[
            "object",
            "decision",
            "x_mm",
            "y_mm",
            "angle_deg",
            "taps",
            "angle_error_deg",
            "distance_to_outline_mm",
        ],
        runs.iter().flat_map(|(n, r)| {
            r.decisions.iter().enumerate().map(move |(i, d)| {
                vec![
                    Cell::from(n.as_str()),
                    i.into(),
                    d.sensor_mm[0].into(),
                    d.sensor_mm[1].into(),
                    d.angle_deg.into(),
                    d.taps.into(),
                    d.angle_error_deg.into(),
                    d.truth.map(|t| t.signed_distance_mm.abs()).into(),
                ]
            })
        }),
    )?;
    let charts: Vec<Chart> = runs
        .iter()
        .zip(&objects)
        .map(|((n, r), (_, o))| trace_chart(n, o, r))
        .collect();
    plot::panels(&dir.join("angle_position_fig8"), (1500, 520), 3, &charts)?;
    section.figures.push("angle_position_fig8".into());

    let closed = runs
        .iter()
        .filter(|(_, r)| r.status == RunStatus::Closed)
        .count();
    let statuses: Vec<String> = runs
        .iter()
        .map(|(n, r)| format!("{n}: {:?}", r.status).to_lowercase())
        .collect();
    section.claims.push(Claim::new(
        "Fig. 8",
        "all three contours are traced closed (threshold 0.8, 2 mm steps)",
        "3 of 3 closed",
        format!("{closed} of 3 closed ({})", statuses.join("; ")),
        closed == 3,
    ));
    let tpd: Vec<f64> = runs
        .iter()
        .filter_map(|(_, r)| r.summary.mean_taps_per_decision)
        .collect();
    let mean_tpd = if tpd.is_empty() {
        f64::NAN
    } else {
        tpd.iter().sum::<f64>() / tpd.len() as f64
    };
    section.claims.push(Claim::new(
        "Fig. 8",
        "about 6 taps per decision (accepted: the paper's 6 within 2×, 3–12)",
        "≈ 6 taps",
        format!("{mean_tpd:.1} taps"),
        (3.0..=12.0).contains(&mean_tpd),
    ));
    section.number(
        "contour following: taps per decision (threshold 0.8)",
        "Fig. 8, §III-D",
        "taps",
        Stated::Value,
        6.0,
        mean_tpd,
        None,
    );
    let errs: Vec<String> = runs
        .iter()
        .map(|(n, r)| {
            format!(
                "{n}: {:.1}°, {:.2} mm",
                r.summary.mean_angle_error_deg.unwrap_or(f64::NAN),
                r.summary.mean_position_error_mm.unwrap_or(f64::NAN)
            )
        })
        .collect();
    section.notes.push(format!(
        "Fig. 8 mean angle error and distance of the traced contour to the outline: {}.",
        errs.join("; ")
    ));
    Ok(())
}

/// One curve of the Fig. 7 panels: a validation result, one point per threshold.
pub struct ErrorCurve<'a> {
    pub name: String,
    pub results: &'a [ThresholdResult],
    pub color: plotters::style::RGBColor,
    /// Also mark every threshold's point.
    pub markers: bool,
}

impl<'a> ErrorCurve<'a> {
    pub fn line(
        name: impl Into<String>,
        results: &'a [ThresholdResult],
        color: plotters::style::RGBColor,
    ) -> Self {
        Self {
            name: name.into(),
            results,
            color,
            markers: false,
        }
    }
}

/// The four panels of Fig. 7 — mean angle and position error against the belief threshold
/// and against the mean reaction time — one line per curve; panel titles start with
/// `prefixes` (`A`–`D` in the paper figure, the mode in a run directory).
pub fn fig7_panels(prefixes: [&str; 4], curves: &[ErrorCurve]) -> Vec<Chart> {
    type Axis = fn(&ThresholdResult) -> f64;
    let threshold: Axis = |t| t.threshold;
    let reaction: Axis = |t| t.mean_reaction_time_taps;
    let angle: Axis = |t| t.mean_angle_error_deg;
    let position: Axis = |t| t.mean_position_error_mm;
    let panels = [
        (
            "angle error vs threshold",
            "belief threshold",
            "mean angle error (deg)",
            threshold,
            angle,
        ),
        (
            "position error vs threshold",
            "belief threshold",
            "mean position error (mm)",
            threshold,
            position,
        ),
        (
            "angle error vs reaction time",
            "mean reaction time (taps)",
            "mean angle error (deg)",
            reaction,
            angle,
        ),
        (
            "position error vs reaction time",
            "mean reaction time (taps)",
            "mean position error (mm)",
            reaction,
            position,
        ),
    ];
    panels
        .into_iter()
        .zip(prefixes)
        .map(|((title, x_label, y_label, x, y), prefix)| Chart {
            title: format!("{prefix}: {title}"),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: curves
                .iter()
                .flat_map(|c| {
                    let points: Vec<(f64, f64)> = c.results.iter().map(|t| (x(t), y(t))).collect();
                    let marks = c
                        .markers
                        .then(|| Series::line("per threshold", points.clone(), c.color).markers());
                    std::iter::once(Series::line(c.name.clone(), points, c.color)).chain(marks)
                })
                .collect(),
            ..Default::default()
        })
        .collect()
}

/// A traced contour over the true outline.
pub fn trace_chart(name: &str, object: &Object, run: &FollowRun) -> Chart {
    let mut outline: Vec<(f64, f64)> = object.outline_mm().iter().map(|p| (p[0], p[1])).collect();
    if let Some(&f) = outline.first() {
        outline.push(f);
    }
    let trace: Vec<(f64, f64)> = run
        .steps
        .iter()
        .map(|s| (s.sensor_mm[0], s.sensor_mm[1]))
        .collect();
    let decisions: Vec<(f64, f64)> = run
        .decisions
        .iter()
        .map(|d| (d.sensor_mm[0], d.sensor_mm[1]))
        .collect();
    Chart {
        title: format!(
            "{name}: {:?}, {:.1} taps/decision",
            run.status,
            run.summary.mean_taps_per_decision.unwrap_or(f64::NAN)
        )
        .to_lowercase(),
        x_label: "x (mm)".into(),
        y_label: "y (mm)".into(),
        series: vec![
            Series::line("true outline", outline, PALETTE[2]),
            Series::line("sensor path", trace, PALETTE[7]).dashed(),
            Series::line("traced contour (decisions)", decisions, PALETTE[1]),
        ],
        equal_aspect: true,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(threshold: f64, taps: f64, angle_deg: f64) -> ThresholdResult {
        ThresholdResult {
            threshold,
            mean_angle_error_deg: angle_deg,
            mean_position_error_mm: 0.0,
            mean_reaction_time_taps: taps,
            std_angle_error_deg: 0.0,
            std_position_error_mm: 0.0,
            std_reaction_time_taps: 0.0,
            capped_trials: 0,
            iterations: 100,
        }
    }

    #[test]
    fn saturation_is_the_fastest_point_within_tolerance_of_the_minimum() {
        // A plateau: the argmin (3.02° at 26 taps) is far from where the curve flattens.
        let curve = vec![
            point(0.1, 3.1, 4.2),
            point(0.3, 4.6, 3.35),
            point(0.5, 6.0, 3.25),
            point(0.85, 26.5, 3.02),
            point(0.95, 42.0, 3.08),
        ];
        let s = saturation(&curve, |r| r.mean_angle_error_deg, 0.5).unwrap();
        assert_eq!(s.threshold, 0.3);
        assert_eq!(s.reaction_time_taps, 4.6);
        assert_eq!(s.min_threshold, 0.85);
        assert!((s.min_error - 3.02).abs() < 1e-12);
        // A zero tolerance gives the argmin itself.
        let s0 = saturation(&curve, |r| r.mean_angle_error_deg, 0.0).unwrap();
        assert_eq!(s0.reaction_time_taps, 26.5);
    }

    #[test]
    fn saturation_skips_non_finite_points_and_handles_empty_curves() {
        let curve = vec![point(0.1, 2.0, f64::NAN), point(0.5, 5.0, 3.0)];
        let s = saturation(&curve, |r| r.mean_angle_error_deg, 0.5).unwrap();
        assert_eq!(s.reaction_time_taps, 5.0);
        assert!(saturation(&[], |r| r.mean_angle_error_deg, 0.5).is_none());
    }
}
