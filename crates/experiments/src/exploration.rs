//! Exploration paper (TacTip edge + Kinect V2 depth vision): exploratory edge servoing around a
//! disk (18 angles × 20 radial classes, p_dec = 2/N_θ, r_fix = 0, exploratory step 3g mm), with
//! every decision episode starting from the visual prior of eq. 9 (precision σ) computed from the
//! contour that `activetouch-vision` extracts from a simulated oblique Kinect V2 frame; the
//! eq. 6 shift keeps the angle belief and eq. 5 corrections are applied in full
//! ([`paper_config`]).
//! Fig. 9 (trajectories), Fig. 10 (errors vs σ), Fig. 11 + Table II (gain sweep, touch alone vs
//! touch + vision at σ = 0.3), Table I (vision only, best fused, touch only).

use crate::common::{self, Effort, BASE_SEED};
use crate::output::{csv, json, Cell};
use crate::plot::{self, Chart, Series, PALETTE};
use crate::report::{Claim, PaperSection, Stated};
use crate::ExperimentError;
use activetouch_control::{EdgeServo, FollowRun, RunStatus};
use activetouch_perception::HistogramModel;
use activetouch_rig::SimFollow;
use activetouch_sim::{EdgeSetup, Object, SensorKind};
use activetouch_vision::{Intrinsics, VisualContour};
use std::path::Path;

pub use activetouch_rig::defaults::exploration::{
    follow_config, paper_config, threshold, SWEEP_SIGMA,
};
pub use activetouch_rig::prior::{
    contour_from_depth, prior_at, sim_depth_frame, visual_prior, PriorUse, DISK_THICKNESS_MM,
    K_NEAREST,
};

/// The disk of the experiments (radius, mm); its thickness for the camera is
/// [`DISK_THICKNESS_MM`].
pub const DISK_RADIUS_MM: f64 = 50.0;

/// The σ sweep of Fig. 10: 10^-2 … 10^2.
pub fn sigmas() -> Vec<f64> {
    vec![0.01, 0.03, 0.1, 0.18, 0.3, 0.5, 1.0, 2.0, 5.0, 10.0, 100.0]
}

/// The visual contour of an object seen by the simulated oblique Kinect V2.
pub fn visual_contour(object: &Object, seed: u64) -> Result<VisualContour, ExperimentError> {
    let (depth, extrinsics) = sim_depth_frame(object, seed)?;
    contour_from_depth(&depth, &Intrinsics::kinect2(), &extrinsics)
        .map(|(c, _)| c)
        .map_err(|e| ExperimentError::Other(format!("vision: {e}")))
}

/// One edge-following run around `object` on the simulated rig: touch alone (`sigma = None`)
/// or touch + vision.
pub fn run_one(
    setup: &EdgeSetup,
    model: &HistogramModel,
    object: &Object,
    contour: Option<&VisualContour>,
    sigma: Option<f64>,
    gain: f64,
    seed: u64,
) -> Result<FollowRun, ExperimentError> {
    let prior: Option<Box<activetouch_control::follow::PriorFn<'_>>> = match (contour, sigma) {
        (Some(c), Some(s)) => Some(visual_prior(setup, c, s, None)),
        _ => None,
    };
    let policy = EdgeServo::paper(gain);
    let config = paper_config(setup);
    Ok(SimFollow::new(setup, model, object, &policy, &config, seed).run(prior)?)
}

/// How the per-decision errors of a run are averaged into one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Averaged {
    /// The mean of |error|: Table II's "average angular error".
    Mean,
    /// The root of the mean squared error: §IV-A computes Table I's and Fig. 10's errors as
    /// "the mean square error of perceived edge orientation relative to that of the actual
    /// edge around the entire loop" (in degrees, so its root). It weighs the few large misses
    /// of a run more than the mean does — which is why the paper's touch-only error at g = 1
    /// is 13.4° in Table I and 5.55° in Table II.
    RootMeanSquare,
}

/// Which per-decision error of a run [`decision_error`] averages.
#[derive(Debug, Clone, Copy)]
pub enum DecisionError<'a> {
    /// |θ_dec − the class of `grid` nearest the true tangent|: the perceptual class error, in
    /// steps of the grid's angle spacing. The papers' angle errors are of this kind: a decision
    /// is a class (eq. 3), and against the continuous tangent even a run of nearest-class
    /// decisions on the 20° grid errs by 5° on average (a uniform offset in ±10°), more than
    /// Table II's fused errors (3.22–4.09°). Counted in classes, errors come in 0°, 20°, 40°…,
    /// which is why the paper's root mean square (Table I, 13.4°) is 2.4 times its mean for the
    /// same run (Table II, 5.55°).
    AngleClass(&'a activetouch_perception::ClassGrid),
    /// |r_est − true signed distance| (the follow log's `radial_error_mm`).
    Radial,
}

/// The class error of a decision's angle: see [`DecisionError::AngleClass`].
pub fn class_angle_error_deg(
    d: &activetouch_control::DecisionRecord,
    grid: &activetouch_perception::ClassGrid,
) -> Option<f64> {
    let t = d.truth?;
    let truth_class = grid.identities_deg()[grid.nearest_identity(t.tangent_deg)];
    Some(activetouch_perception::wrap_angle_deg(d.angle_deg - truth_class).abs())
}

/// The per-decision errors `error` of a run averaged as `how`, and
/// the standard error of that average (for the root mean square by the delta method:
/// SE(√m) ≈ SE(m) / (2√m), m the mean square); (NaN, NaN) without decisions.
pub fn decision_error(run: &FollowRun, error: DecisionError<'_>, how: Averaged) -> (f64, f64) {
    let v: Vec<f64> = run
        .decisions
        .iter()
        .filter_map(|d| match error {
            DecisionError::AngleClass(grid) => class_angle_error_deg(d, grid),
            DecisionError::Radial => d.radial_error_mm,
        })
        .map(|e| match how {
            Averaged::Mean => e.abs(),
            Averaged::RootMeanSquare => e * e,
        })
        .collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let se = if n < 2 {
        f64::NAN
    } else {
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        (var / n as f64).sqrt()
    };
    match how {
        Averaged::Mean => (m, se),
        Averaged::RootMeanSquare => {
            let root = m.sqrt();
            (root, if root > 0.0 { se / (2.0 * root) } else { se })
        }
    }
}

/// Seeds of the touch-alone runs at g = 2 whose median "contacts before lost" is reported.
pub fn loss_seeds(effort: Effort) -> usize {
    if effort.quick {
        5
    } else {
        11
    }
}

fn label(sigma: Option<f64>) -> String {
    match sigma {
        None => "touch only".into(),
        Some(0.0) => "vision only".into(),
        Some(s) => format!("σ = {s}"),
    }
}

pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Object exploration using vision and active touch (TacTip + Kinect V2)".into(),
        paper_file: "visuo-tactile-exploration.txt".into(),
        ..Default::default()
    };
    let setup = EdgeSetup::tactip_edge();
    crate::progress::stage("Fig. 5: example taps");
    crate::examples::fig5(
        dir,
        SensorKind::TactipEdge,
        "exploration_fig5",
        &mut section,
    )?;
    crate::progress::stage("training the TacTip edge model");
    let trained = common::train_edge(&setup, BASE_SEED)?;
    let disk = Object::disk([0.0, 0.0], DISK_RADIUS_MM)?;
    let _ = effort;
    section.notes.push(
        "Angle errors are counted in classes, as the paper's must be (Table II's fused errors \
         are below the 5° a nearest-class decision on the 20° grid errs by against a continuous \
         tangent): the decided class against the class nearest the true tangent (the follow \
         logs and the `*_tangent_angle_error_deg` columns keep the continuous error); see \
         docs/reproduction.md."
            .into(),
    );
    crate::progress::stage("Fig. 9A: the visual contour");
    let contour = match visual_contour(&disk, BASE_SEED + 200) {
        Ok(c) => Some(c),
        Err(e) => {
            tracing::warn!("vision gave no contour ({e}); exploration runs use touch alone");
            section.notes.push(format!(
                "Vision failed ({e}); only touch-alone runs were made."
            ));
            None
        }
    };
    if let Some(c) = &contour {
        let radii: Vec<f64> = c.points_mm().iter().map(|p| p[0].hypot(p[1])).collect();
        let mean_r = radii.iter().sum::<f64>() / radii.len().max(1) as f64;
        json(dir, "exploration_visual_contour", &c.points_mm())?;
        section.notes.push(format!(
            "Visual contour: {} points, mean radius {:.1} mm for the {DISK_RADIUS_MM} mm disk.",
            radii.len(),
            mean_r
        ));
        section.claims.push(Claim::new(
            "Fig. 9A",
            "the visual contour lies inside the object",
            "inside",
            format!("mean radius {mean_r:.1} mm vs {DISK_RADIUS_MM} mm"),
            mean_r < DISK_RADIUS_MM,
        ));
    }

    // σ sweep at g = 1 (Figs. 9, 10; Table I).
    let mut conditions: Vec<Option<f64>> = vec![None];
    if contour.is_some() {
        conditions.push(Some(0.0));
        conditions.extend(sigmas().into_iter().map(Some));
    }
    let mut sweep: Vec<(Option<f64>, FollowRun)> = Vec::new();
    for (k, s) in conditions.iter().enumerate() {
        crate::progress::stage(&format!(
            "Figs. 9-10: sigma sweep, run {} of {}",
            k + 1,
            conditions.len()
        ));
        let run = run_one(
            &setup,
            &trained.model,
            &disk,
            contour.as_ref(),
            *s,
            1.0,
            BASE_SEED + 400 + k as u64,
        )?;
        sweep.push((*s, run));
    }
    // Angle errors as the papers count them (see `DecisionError::AngleClass`); the follow
    // log's error against the continuous tangent is kept as `mean_tangent_angle_error_deg`.
    let angle_class = DecisionError::AngleClass(setup.grid());
    let rows = sweep.iter().map(|(s, r)| {
        vec![
            Cell::from(label(*s)),
            Cell::from(s.unwrap_or(f64::INFINITY)),
            Cell::from(format!("{:?}", r.status).to_lowercase()),
            decision_error(r, angle_class, Averaged::RootMeanSquare)
                .0
                .into(),
            decision_error(r, DecisionError::Radial, Averaged::RootMeanSquare)
                .0
                .into(),
            decision_error(r, angle_class, Averaged::Mean).0.into(),
            r.summary.mean_radial_error_mm.into(),
            r.summary.mean_angle_error_deg.into(),
            r.summary.mean_position_error_mm.into(),
            r.summary.mean_taps_per_decision.into(),
        ]
    });
    csv(
        dir,
        "exploration_fig10",
        &[
            "condition",
            "sigma",
            "status",
            "rms_angle_error_deg",
            "rms_radial_error_mm",
            "mean_angle_error_deg",
            "mean_radial_error_mm",
            "mean_tangent_angle_error_deg",
            "mean_position_error_mm",
            "taps_per_decision",
        ],
        rows,
    )?;
    json(
        dir,
        "exploration_fig10",
        &sweep
            .iter()
            .map(|(s, r)| {
                serde_json::json!({"condition": label(*s), "sigma": s, "status": r.status,
            "rms_angle_error_deg": decision_error(r, angle_class, Averaged::RootMeanSquare).0,
            "rms_radial_error_mm": decision_error(r, DecisionError::Radial, Averaged::RootMeanSquare).0,
            "summary": r.summary})
            })
            .collect::<Vec<_>>(),
    )?;
    let fused: Vec<(f64, &FollowRun)> = sweep
        .iter()
        .filter_map(|(s, r)| s.filter(|&x| x > 0.0).map(|x| (x, r)))
        .collect();
    if !fused.is_empty() {
        let rms_a = |r: &FollowRun| {
            Some(
                decision_error(
                    r,
                    DecisionError::AngleClass(setup.grid()),
                    Averaged::RootMeanSquare,
                )
                .0,
            )
        };
        let rms_r = |r: &FollowRun| {
            Some(decision_error(r, DecisionError::Radial, Averaged::RootMeanSquare).0)
        };
        let pts = |f: &dyn Fn(&FollowRun) -> Option<f64>| -> Vec<(f64, f64)> {
            fused
                .iter()
                .filter_map(|(s, r)| f(r).map(|v| (*s, v)))
                .collect()
        };
        let flat = |v: Option<f64>| -> Vec<(f64, f64)> {
            v.map(|y| vec![(0.01, y), (100.0, y)]).unwrap_or_default()
        };
        let touch = sweep.iter().find(|(s, _)| s.is_none()).map(|(_, r)| r);
        let vis = sweep.iter().find(|(s, _)| *s == Some(0.0)).map(|(_, r)| r);
        let charts = vec![
            Chart {
                title: "Fig. 10A: angular error vs σ".into(),
                x_label: "σ".into(),
                y_label: "rms angle error (deg)".into(),
                series: vec![
                    Series::line("touch + vision", pts(&rms_a), PALETTE[0]),
                    Series::line("touch only", flat(touch.and_then(rms_a)), PALETTE[2]).dashed(),
                    Series::line("vision only", flat(vis.and_then(rms_a)), PALETTE[1]).dashed(),
                ],
                log_x: true,
                ..Default::default()
            },
            Chart {
                title: "Fig. 10B: radial error vs σ".into(),
                x_label: "σ".into(),
                y_label: "rms radial error (mm)".into(),
                series: vec![
                    Series::line("touch + vision", pts(&rms_r), PALETTE[0]),
                    Series::line("touch only", flat(touch.and_then(rms_r)), PALETTE[2]).dashed(),
                    Series::line("vision only", flat(vis.and_then(rms_r)), PALETTE[1]).dashed(),
                ],
                log_x: true,
                ..Default::default()
            },
        ];
        plot::panels(&dir.join("exploration_fig10"), (1200, 450), 2, &charts)?;
        section.figures.push("exploration_fig10".into());
    }
    let shown: Vec<&(Option<f64>, FollowRun)> = sweep
        .iter()
        .filter(|(s, _)| {
            matches!(s, None | Some(0.0)) || [0.1, 0.3, 2.0].contains(&s.unwrap_or(-1.0))
        })
        .collect();
    let mut charts: Vec<Chart> = shown
        .iter()
        .map(|(s, r)| crate::angle_position::trace_chart(&label(*s), &disk, r))
        .collect();
    if let Some(c) = &contour {
        for ch in &mut charts {
            ch.series.push(
                Series::line(
                    "visual contour",
                    c.points_mm().iter().map(|p| (p[0], p[1])).collect(),
                    PALETTE[4],
                )
                .markers(),
            );
        }
    }
    plot::panels(&dir.join("exploration_fig9"), (1500, 900), 3, &charts)?;
    section.figures.push("exploration_fig9".into());

    // Table I and the U-shape.
    let get = |s: Option<f64>| sweep.iter().find(|(x, _)| *x == s).map(|(_, r)| r);
    let touch = get(None);
    // Table I and Fig. 10 average as §IV-A says: the root mean square over the decisions.
    let table1 = |r: &FollowRun, error| decision_error(r, error, Averaged::RootMeanSquare);
    let e_a = |r: Option<&FollowRun>| r.map_or(f64::NAN, |r| table1(r, angle_class).0);
    let e_r = |r: Option<&FollowRun>| r.map_or(f64::NAN, |r| table1(r, DecisionError::Radial).0);
    if !fused.is_empty() {
        let best_a = fused
            .iter()
            .map(|(s, r)| (*s, e_a(Some(r))))
            .filter(|(_, e)| e.is_finite())
            .fold((0.0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
        let best_r = fused
            .iter()
            .map(|(s, r)| (*s, e_r(Some(r))))
            .filter(|(_, e)| e.is_finite())
            .fold((0.0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
        let vis = get(Some(0.0));
        csv(
            dir,
            "exploration_table1",
            &[
                "error",
                "vision_only",
                "touch_and_vision_best",
                "best_sigma",
                "touch_only",
            ],
            vec![
                vec![
                    Cell::from("angular_deg"),
                    e_a(vis).into(),
                    best_a.1.into(),
                    best_a.0.into(),
                    e_a(touch).into(),
                ],
                vec![
                    Cell::from("radial_mm"),
                    e_r(vis).into(),
                    best_r.1.into(),
                    best_r.0.into(),
                    e_r(touch).into(),
                ],
            ],
        )?;
        // Standard errors over the decisions of each run.
        let se_of = |s: Option<f64>, angle: bool| {
            let error = if angle {
                angle_class
            } else {
                DecisionError::Radial
            };
            sweep
                .iter()
                .find(|(x, _)| *x == s)
                .map(|(_, r)| table1(r, error).1)
                .unwrap_or(f64::NAN)
        };
        // A U: the best σ strictly inside the sweep and within a factor 3 of the paper's, and
        // its error below both uni-modal ends by more than two standard errors of the
        // difference.
        let u_shape = |best: (f64, f64), paper_sigma: f64, angle: bool, vis: f64, touch: f64| {
            let interior = best.0 > sigmas()[0] && best.0 < sigmas()[sigmas().len() - 1];
            let near = (best.0 / paper_sigma).max(paper_sigma / best.0) <= 3.0;
            let se_b = se_of(Some(best.0), angle);
            let margin = |se_end: f64| 2.0 * (se_b * se_b + se_end * se_end).sqrt();
            let m_vis = margin(se_of(Some(0.0), angle));
            let m_touch = margin(se_of(None, angle));
            let below = best.1 + m_vis < vis && best.1 + m_touch < touch;
            (interior && near && below, m_vis, m_touch)
        };
        let (u_a, ma_vis, ma_touch) = u_shape(best_a, 0.30, true, e_a(vis), e_a(touch));
        let (u_r, mr_vis, mr_touch) = u_shape(best_r, 0.18, false, e_r(vis), e_r(touch));
        section.claims.push(Claim::new(
            "Fig. 10A / Table I",
            "angular error is U-shaped in σ: the best σ strictly inside 0.01–100 and within 3× of \
             0.30, its error below vision alone and touch alone by more than 2 SE",
            "vision 16.1°, fused 5.8° (σ = 0.30), touch 13.4°",
            format!(
                "vision {:.1}°, fused {:.1}° (σ = {}), touch {:.1}° (2 SE margins {ma_vis:.2}° / \
                 {ma_touch:.2}°)",
                e_a(vis),
                best_a.1,
                best_a.0,
                e_a(touch)
            ),
            u_a,
        ));
        section.claims.push(Claim::new(
            "Fig. 10B / Table I",
            "radial error is U-shaped in σ: the best σ strictly inside and within 3× of 0.18, \
             its error below both uni-modal ends by more than 2 SE",
            "vision 6.9 mm, fused 2.1 mm (σ = 0.18), touch 3.4 mm",
            format!(
                "vision {:.2} mm, fused {:.2} mm (σ = {}), touch {:.2} mm (2 SE margins \
                 {mr_vis:.2} / {mr_touch:.2} mm)",
                e_r(vis),
                best_r.1,
                best_r.0,
                e_r(touch)
            ),
            u_r,
        ));
        section.shape(
            "angular error vs σ: a U with its minimum near 0.30",
            "Fig. 10A, §IV-B",
            format!("minimum {:.2}° at σ = {}", best_a.1, best_a.0),
            u_a,
        );
        section.shape(
            "radial error vs σ: a U with its minimum near 0.18",
            "Fig. 10B, §IV-B",
            format!("minimum {:.2} mm at σ = {}", best_r.1, best_r.0),
            u_r,
        );
        let t1 = "Table I";
        let n_se = |s: Option<f64>, angle: bool| Some(se_of(s, angle));
        section.number(
            "vision only: angular error",
            t1,
            "°",
            Stated::Value,
            16.1,
            e_a(vis),
            n_se(Some(0.0), true),
        );
        section.number(
            "touch + vision, best σ: angular error",
            t1,
            "°",
            Stated::Value,
            5.8,
            best_a.1,
            n_se(Some(best_a.0), true),
        );
        section.number(
            "touch only: angular error",
            t1,
            "°",
            Stated::Value,
            13.4,
            e_a(touch),
            n_se(None, true),
        );
        section.number(
            "vision only: radial error",
            t1,
            "mm",
            Stated::Value,
            6.9,
            e_r(vis),
            n_se(Some(0.0), false),
        );
        section.number(
            "touch + vision, best σ: radial error",
            t1,
            "mm",
            Stated::Value,
            2.1,
            best_r.1,
            n_se(Some(best_r.0), false),
        );
        section.number(
            "touch only: radial error",
            t1,
            "mm",
            Stated::Value,
            3.4,
            e_r(touch),
            n_se(None, false),
        );
        section.number(
            "best σ for the angular error",
            "Table I, Fig. 10A",
            "",
            Stated::Value,
            0.30,
            best_a.0,
            None,
        );
        section.number(
            "best σ for the radial error",
            "Table I, Fig. 10B",
            "",
            Stated::Value,
            0.18,
            best_r.0,
            None,
        );
    }
    if let Some(t) = touch {
        section.number(
            "touch only: taps per decision at p_dec = 2/N_θ (g = 1)",
            "§III-A (t_dec ∼ 3 taps)",
            "taps",
            Stated::Value,
            3.0,
            t.summary.mean_taps_per_decision.unwrap_or(f64::NAN),
            None,
        );
    }
    if let Some(t) = touch {
        let mean_d: Vec<f64> = t
            .decisions
            .iter()
            .filter_map(|d| d.truth.map(|x| x.signed_distance_mm))
            .collect();
        let m = mean_d.iter().sum::<f64>() / mean_d.len().max(1) as f64;
        section.claims.push(Claim::new(
            "Fig. 9E",
            "the tactile trajectory lies outside the object",
            "outside",
            format!("mean signed distance of the traced contour {m:+.2} mm (+ = outside)"),
            m > 0.0,
        ));
    }

    // Gain sweep (Fig. 11, Table II).
    let gains = [0.5, 1.0, 1.5, 2.0];
    let mut table2 = Vec::new();
    let mut charts_touch = Vec::new();
    let mut charts_fused = Vec::new();
    let mut status_touch = Vec::new();
    let mut status_fused = Vec::new();
    type MeanSe = Option<(f64, f64)>;
    let mut table2_errors: Vec<(f64, MeanSe, MeanSe)> = Vec::new();
    let angle_class = DecisionError::AngleClass(setup.grid());
    let mut touch_g2: Option<FollowRun> = None;
    let n_gains = gains.len();
    for (k, g) in gains.into_iter().enumerate() {
        crate::progress::stage(&format!("Fig. 11: gain {} of {n_gains}", k + 1));
        let t = run_one(
            &setup,
            &trained.model,
            &disk,
            None,
            None,
            g,
            BASE_SEED + 500 + k as u64,
        )?;
        charts_touch.push(crate::angle_position::trace_chart(
            &format!("touch, g = {g}"),
            &disk,
            &t,
        ));
        status_touch.push(t.status);
        // Table II gives no touch-alone error at g = 2 (the run is lost).
        let t_err = (g < 2.0).then(|| decision_error(&t, angle_class, Averaged::Mean));
        if g == 2.0 {
            touch_g2 = Some(t.clone());
        }
        let f = if contour.is_some() {
            let f = run_one(
                &setup,
                &trained.model,
                &disk,
                contour.as_ref(),
                Some(SWEEP_SIGMA),
                g,
                BASE_SEED + 510 + k as u64,
            )?;
            charts_fused.push(crate::angle_position::trace_chart(
                &format!("touch + vision (σ = {SWEEP_SIGMA}), g = {g}"),
                &disk,
                &f,
            ));
            status_fused.push(f.status);
            Some(f)
        } else {
            None
        };
        table2_errors.push((
            g,
            t_err,
            f.as_ref()
                .map(|f| decision_error(f, angle_class, Averaged::Mean)),
        ));
        table2.push(vec![
            Cell::from(g),
            Cell::from(format!("{:?}", t.status).to_lowercase()),
            decision_error(&t, angle_class, Averaged::Mean).0.into(),
            t.summary.mean_angle_error_deg.into(),
            Cell::from(
                f.as_ref()
                    .map(|f| format!("{:?}", f.status).to_lowercase())
                    .unwrap_or_default(),
            ),
            f.as_ref()
                .map(|f| decision_error(f, angle_class, Averaged::Mean).0)
                .into(),
            f.as_ref()
                .and_then(|f| f.summary.mean_angle_error_deg)
                .into(),
        ]);
    }
    csv(
        dir,
        "exploration_table2",
        &[
            "gain",
            "touch_status",
            "touch_angle_error_deg",
            "touch_tangent_angle_error_deg",
            "fused_status",
            "fused_angle_error_deg",
            "fused_tangent_angle_error_deg",
        ],
        table2,
    )?;
    charts_touch.extend(charts_fused);
    plot::panels(
        &dir.join("exploration_fig11"),
        (1600, 850),
        4,
        &charts_touch,
    )?;
    section.figures.push("exploration_fig11".into());
    // Table II: fused better than touch alone at every gain where touch alone completes.
    let better: Vec<String> = table2_errors
        .iter()
        .filter_map(|&(g, t, f)| {
            let (t, f) = (t?, f?);
            Some(format!(
                "g = {g}: {:.2}° vs {:.2}° (2 SE {:.2}°)",
                f.0,
                t.0,
                2.0 * (f.1 * f.1 + t.1 * t.1).sqrt()
            ))
        })
        .collect();
    let fused_better = !table2_errors.is_empty()
        && table2_errors.iter().all(|&(_, t, f)| match (t, f) {
            (Some(t), Some(f)) => f.0 + 2.0 * (f.1 * f.1 + t.1 * t.1).sqrt() < t.0,
            (None, _) => true,
            (Some(_), None) => false,
        });
    if contour.is_some() {
        section.claims.push(Claim::new(
            "Table II",
            "touch + vision has a smaller angular error than touch alone at every gain touch \
             alone completes (by more than 2 SE)",
            "3.35 / 4.09 / 3.27° vs 4.08 / 5.55 / 4.47°",
            better.join("; "),
            fused_better,
        ));
    }
    let paper_fused = [3.35, 4.09, 3.27, 3.22];
    let paper_touch = [Some(4.08), Some(5.55), Some(4.47), None];
    for (k, &(g, t, f)) in table2_errors.iter().enumerate() {
        if let Some(f) = f {
            section.number(
                format!("touch + vision (σ = 0.3), g = {g}: angular error"),
                "Table II",
                "°",
                Stated::Value,
                paper_fused[k],
                f.0,
                Some(f.1),
            );
        }
        if let (Some(p), Some(t)) = (paper_touch[k], t) {
            section.number(
                format!("touch only, g = {g}: angular error"),
                "Table II",
                "°",
                Stated::Value,
                p,
                t.0,
                Some(t.1),
            );
        }
    }
    // Contacts before touch alone is lost at g = 2: median over seeds of the taps of the runs
    // (a run that does not get lost counts as never lost, above every lost one).
    let mut contacts: Vec<f64> = Vec::new();
    for k in 0..loss_seeds(effort) {
        crate::progress::stage(&format!(
            "contacts before the loss at g = 2, seed {} of {}",
            k + 1,
            loss_seeds(effort)
        ));
        let run = if let (0, Some(r)) = (k, touch_g2.as_ref()) {
            r.clone()
        } else {
            run_one(
                &setup,
                &trained.model,
                &disk,
                None,
                None,
                2.0,
                BASE_SEED + 503 + 1000 * k as u64,
            )?
        };
        contacts.push(match run.status {
            RunStatus::Lost => run.summary.n_taps as f64,
            _ => f64::INFINITY,
        });
    }
    contacts.sort_by(f64::total_cmp);
    let median = contacts[contacts.len() / 2];
    let lost = contacts.iter().filter(|c| c.is_finite()).count();
    section.number(
        format!(
            "touch only, g = 2: contacts before lost (median of {} seeds, {lost} lost)",
            contacts.len()
        ),
        "§IV-A, Fig. 11D (≈ 10)",
        "taps",
        Stated::Value,
        10.0,
        median,
        None,
    );
    let fmt = |v: &[RunStatus]| {
        v.iter()
            .map(|s| format!("{s:?}").to_lowercase())
            .collect::<Vec<_>>()
            .join("/")
    };
    section.claims.push(Claim::new(
        "Fig. 11 / Table II",
        "touch alone completes the contour at g = 0.5, 1, 1.5 and is lost at g = 2",
        "closed/closed/closed/lost",
        fmt(&status_touch),
        status_touch[..3].iter().all(|s| *s == RunStatus::Closed)
            && status_touch[3] == RunStatus::Lost,
    ));
    if !status_fused.is_empty() {
        section.claims.push(Claim::new(
            "Fig. 11H / Table II",
            "touch + vision (σ = 0.3) completes the contour at every gain, including g = 2",
            "closed at all four gains",
            fmt(&status_fused),
            status_fused.iter().all(|s| *s == RunStatus::Closed),
        ));
    }
    Ok(section)
}

#[cfg(test)]
mod tests {
    use super::*;
    use activetouch_control::{DecisionRecord, TrueEdge};
    use activetouch_perception::ClassGrid;

    fn decided(angle_deg: f64, tangent_deg: Option<f64>) -> DecisionRecord {
        DecisionRecord {
            tap: 0,
            sensor_mm: [0.0, 0.0],
            angle_deg,
            probability: 0.5,
            radial_estimate_mm: 0.0,
            taps: 3,
            forced: false,
            truth: tangent_deg.map(|t| TrueEdge {
                signed_distance_mm: 0.0,
                tangent_deg: t,
                nearest_mm: [0.0, 0.0],
            }),
            angle_error_deg: None,
            radial_error_mm: None,
        }
    }

    #[test]
    fn class_angle_error_counts_whole_classes_around_the_circle() {
        let grid = ClassGrid::new(
            vec![0.0],
            (0..18).map(|i| 20.0 * i as f64).collect::<Vec<_>>(),
        )
        .unwrap();
        let e = |angle, tangent| class_angle_error_deg(&decided(angle, Some(tangent)), &grid);
        // The nearest class of the tangent is what a decision is judged against.
        assert_eq!(e(20.0, 29.0), Some(0.0));
        assert_eq!(e(20.0, 31.0), Some(20.0));
        // Across 0°/360°: 355° is nearest class 0°, one class from 340° and from 20°.
        assert_eq!(e(340.0, 355.0), Some(20.0));
        assert_eq!(e(20.0, 355.0), Some(20.0));
        assert_eq!(e(180.0, 1.0), Some(180.0));
        assert_eq!(class_angle_error_deg(&decided(20.0, None), &grid), None);
    }
}
