//! Figures of a single run, for its `--run-dir` run directory: drawn from the run's
//! own output (the JSON log of `follow` / `manipulate`, the result of `validate`, the model and
//! training data of `train`), written as SVG + PNG into `<run dir>/figures/`, and described by
//! [`RunFigure`]s that the run's manifest lists.
//!
//! - `follow`: `trajectory` (true sensor path, believed edge points and decisions over the true
//!   outline), `belief` (angle-marginal maximum against the threshold, MAP angle and MAP radial
//!   location per tap, decisions marked), `errors` (angle and radial error per decision).
//! - `manipulate`: `trajectory` (x_traj(t), true and estimated location), `belief` (MAP location
//!   with its 90 % credible interval, and the MAP class probability), `errors` (tracking and
//!   perception error vs time).
//! - `validate`: `errors` (mean angle and position errors vs threshold and vs reaction time, as
//!   the angle/position paper's Fig. 7).
//! - `train`: `classes` (training taps per class and the mean log-likelihood of each class's
//!   training taps under its own histograms, eqs. 3 and 7).

use crate::angle_position::{fig7_panels, ErrorCurve};
use crate::plot::{self, heat, Chart, Drawing, Series, PALETTE};
use crate::ExperimentError;
use activetouch_control::{DecisionRecord, FollowStep, ManipulateStep};
use activetouch_perception::validation::ValidationResult;
use activetouch_perception::{Dataset, HistogramModel};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Sub-directory of the run directory that holds the figures.
pub const FIGURES_DIR: &str = "figures";
const BLACK_LINE: RGBColor = RGBColor(0, 0, 0);
const FONT: &str = "sans-serif";

/// One figure written into a run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFigure {
    /// Short name, also the file stem (`trajectory`, `belief`, `errors`, `classes`).
    pub name: String,
    /// What the figure shows, in words.
    pub title: String,
    /// Files relative to the run directory: the SVG and the PNG.
    pub files: Vec<PathBuf>,
    /// Pixel size `[width, height]` of the PNG (read back from the written file).
    pub size_px: [u32; 2],
}

/// What the figures of a `follow` run read from its `run.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct FollowLog {
    #[serde(default)]
    pub object: Option<String>,
    /// The true outline (mm), closed or not.
    pub outline_mm: Vec<[f64; 2]>,
    pub decisions: Vec<DecisionRecord>,
    pub steps: Vec<FollowStep>,
    /// The run's `FollowConfig` (only `threshold` is read).
    #[serde(default)]
    pub config: Option<serde_json::Value>,
}

impl FollowLog {
    fn threshold(&self) -> Option<f64> {
        self.config.as_ref()?.get("threshold")?.as_f64()
    }
}

/// The disturbance of a manipulation run as `run.json` records it.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct LoggedDisturbance {
    pub mm: f64,
    pub at_s: f64,
}

/// What the figures of a `manipulate` run read from its `run.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct ManipulateLog {
    #[serde(default)]
    pub alpha: Option<f64>,
    #[serde(default)]
    pub disturbance: Option<LoggedDisturbance>,
    pub steps: Vec<ManipulateStep>,
}

fn io_err(path: &Path, source: std::io::Error) -> ExperimentError {
    ExperimentError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ExperimentError> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| ExperimentError::Other(format!("{}: not a run log: {e}", path.display())))
}

/// Writes the figures of a finished run of `command` into `run_dir/figures/`.
///
/// `output` is the command's output (`run.json`, `validation.json`, `model.bin`); `data` is the
/// training data of `train` (optional: without it the own-class log-likelihood panel is left
/// out). Commands without figures return an empty list.
pub fn figures_for_run(
    command: &str,
    output: &Path,
    data: Option<&Path>,
    run_dir: &Path,
) -> Result<Vec<RunFigure>, ExperimentError> {
    match command {
        "follow" => follow_figures(&read_json(output)?, run_dir),
        "manipulate" => manipulate_figures(&read_json(output)?, run_dir),
        "validate" => validate_figures(&read_json(output)?, run_dir),
        "train" => {
            let model = HistogramModel::load(output)?;
            let data = data.map(Dataset::load_npz).transpose()?;
            train_figures(&model, data.as_ref(), run_dir)
        }
        _ => Ok(Vec::new()),
    }
}

/// Renders `drawing` as `run_dir/figures/<name>.{svg,png}` and checks that the PNG decodes.
fn write<D: Drawing>(
    run_dir: &Path,
    name: &str,
    title: &str,
    size: (u32, u32),
    drawing: &D,
) -> Result<RunFigure, ExperimentError> {
    let dir = run_dir.join(FIGURES_DIR);
    std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let stem = dir.join(name);
    plot::render(&stem, size, drawing)?;
    let png = stem.with_extension("png");
    let size_px = decoded_png_size(&png)?;
    let relative = Path::new(FIGURES_DIR).join(name);
    Ok(RunFigure {
        name: name.to_string(),
        title: title.to_string(),
        files: vec![
            relative.with_extension("svg"),
            relative.with_extension("png"),
        ],
        size_px,
    })
}

/// Decodes a PNG completely and returns its size; an error names the file.
pub fn decoded_png_size(path: &Path) -> Result<[u32; 2], ExperimentError> {
    let bad = |reason: String| ExperimentError::Plot {
        path: path.display().to_string(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder
        .read_info()
        .map_err(|e| bad(format!("not a readable PNG: {e}")))?;
    let len = reader
        .output_buffer_size()
        .ok_or_else(|| bad("PNG too large".into()))?;
    let mut buf = vec![0u8; len];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| bad(format!("PNG does not decode: {e}")))?;
    Ok([info.width, info.height])
}

struct Stack<'a> {
    charts: &'a [Chart],
    columns: usize,
}

impl Drawing for Stack<'_> {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let rows = self.charts.len().div_ceil(self.columns).max(1);
        for (area, c) in a.split_evenly((rows, self.columns)).iter().zip(self.charts) {
            plot::draw_chart(area, c)?;
        }
        Ok(())
    }
}

fn stack<'a>(charts: &'a [Chart], columns: usize) -> Stack<'a> {
    Stack {
        charts,
        columns: columns.max(1),
    }
}

fn closed(points: &[[f64; 2]]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[1])).collect();
    if let (Some(&first), Some(&last)) = (out.first(), out.last()) {
        if first != last {
            out.push(first);
        }
    }
    out
}

fn horizontal(name: &str, y: f64, x0: f64, x1: f64, color: RGBColor) -> Series {
    Series::line(name, vec![(x0, y), (x1, y)], color).dashed()
}

fn angle_360(deg: f64) -> f64 {
    deg.rem_euclid(360.0)
}

/// A path over an outline at equal scale. The path is drawn segment by segment: plotters joins
/// a thick polyline with mitres, which spike where a path turns back on itself (as the radial
/// corrections do).
struct Trajectory {
    title: String,
    outline: Vec<(f64, f64)>,
    path: Vec<(f64, f64)>,
    believed: Vec<(f64, f64)>,
    decisions: Vec<(f64, f64)>,
}

impl Drawing for Trajectory {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let all = || {
            [&self.outline, &self.path, &self.believed, &self.decisions]
                .into_iter()
                .flatten()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
        };
        let (mut lo, mut hi) = (
            (f64::INFINITY, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in all() {
            lo = (lo.0.min(p.0), lo.1.min(p.1));
            hi = (hi.0.max(p.0), hi.1.max(p.1));
        }
        if !lo.0.is_finite() {
            (lo, hi) = ((0.0, 0.0), (1.0, 1.0));
        }
        let path_color = PALETTE[2];
        let legend = [
            Series::line("true outline", Vec::new(), BLACK_LINE),
            Series::line("sensor path", Vec::new(), path_color),
            Series::line("believed edge", Vec::new(), PALETTE[4]).markers(),
            Series::line("decision (sensor)", Vec::new(), PALETTE[0]).markers(),
        ];
        // The legend in a column of its own, beside the plot rather than over the path.
        let legend_width = plot::legend_width(&legend, a.dim_in_pixel().0);
        let (a, legend_area) = a.split_horizontally(a.dim_in_pixel().0 - legend_width);
        // Equal scale on both axes, 5 % margin.
        let (w, h) = a.dim_in_pixel();
        let (w, h) = (
            w.saturating_sub(80).max(1) as f64,
            h.saturating_sub(80).max(1) as f64,
        );
        let scale = ((hi.0 - lo.0) / w).max((hi.1 - lo.1) / h).max(1e-9) * 1.1;
        let (cx, cy) = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
        let (hw, hh) = (scale * w / 2.0, scale * h / 2.0);
        let mut ctx = ChartBuilder::on(&a)
            .caption(
                &self.title,
                (FONT, plot::caption_size(&self.title, a.dim_in_pixel().0)),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(cx - hw..cx + hw, cy - hh..cy + hh)
            .map_err(|x| e(&x))?;
        ctx.configure_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .x_label_formatter(&|v| plot::tick_label(*v, 2.0 * hw))
            .y_label_formatter(&|v| plot::tick_label(*v, 2.0 * hh))
            .label_style((FONT, 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|x| e(&x))?;
        ctx.draw_series(LineSeries::new(
            self.outline.clone(),
            BLACK_LINE.stroke_width(2),
        ))
        .map_err(|x| e(&x))?;
        ctx.draw_series(
            self.path
                .windows(2)
                .map(|s| PathElement::new(vec![s[0], s[1]], path_color.stroke_width(2))),
        )
        .map_err(|x| e(&x))?;
        for (points, color, r) in [
            (&self.believed, PALETTE[4], 2),
            (&self.decisions, PALETTE[0], 3),
        ] {
            ctx.draw_series(points.iter().map(|&p| Circle::new(p, r, color.filled())))
                .map_err(|x| e(&x))?;
        }
        plot::draw_legend(&legend_area, &legend)?;
        Ok(())
    }
}

/// The `follow` figures: trajectory, belief evolution and (with ground truth) errors.
pub fn follow_figures(log: &FollowLog, run_dir: &Path) -> Result<Vec<RunFigure>, ExperimentError> {
    let object = log.object.as_deref().unwrap_or("object");
    let mut figures = Vec::new();

    let trajectory = Trajectory {
        title: format!(
            "{object}: {} taps, {} decisions",
            log.steps.len(),
            log.decisions.len()
        ),
        outline: closed(&log.outline_mm),
        path: log
            .steps
            .iter()
            .map(|s| (s.sensor_mm[0], s.sensor_mm[1]))
            .collect(),
        believed: log
            .steps
            .iter()
            .map(|s| (s.believed_edge_mm[0], s.believed_edge_mm[1]))
            .collect(),
        decisions: log
            .decisions
            .iter()
            .map(|d| (d.sensor_mm[0], d.sensor_mm[1]))
            .collect(),
    };
    figures.push(write(
        run_dir,
        "trajectory",
        "sensor path, believed edge points and decisions over the true outline",
        (900, 800),
        &trajectory,
    )?);

    let n = log.steps.len().max(1) as f64;
    let tap = |s: &FollowStep| s.tap as f64;
    let decided: Vec<&FollowStep> = log.steps.iter().filter(|s| s.decided).collect();
    let mut confidence = vec![
        Series::line(
            "max P(angle)",
            log.steps.iter().map(|s| (tap(s), s.confidence)).collect(),
            PALETTE[2],
        ),
        Series::line(
            "decision",
            decided.iter().map(|s| (tap(s), s.confidence)).collect(),
            PALETTE[0],
        )
        .markers(),
    ];
    let mut top = log.steps.iter().map(|s| s.confidence).fold(0.0, f64::max);
    if let Some(t) = log.threshold() {
        confidence.push(horizontal("threshold", t, 0.0, n, BLACK_LINE));
        top = top.max(t);
    }
    let top = (top * 1.1).clamp(1e-3, 1.05);
    let belief = [
        Chart {
            title: "belief: largest angle-marginal probability".into(),
            x_label: "tap".into(),
            y_label: "probability".into(),
            series: confidence,
            y_range: Some((0.0, top)),
            ..Default::default()
        },
        Chart {
            title: "MAP edge angle".into(),
            x_label: "tap".into(),
            y_label: "angle (deg)".into(),
            series: vec![
                Series::line(
                    "true tangent",
                    log.steps
                        .iter()
                        .filter_map(|s| s.truth.map(|t| (tap(s), angle_360(t.tangent_deg))))
                        .collect(),
                    BLACK_LINE,
                )
                .markers(),
                Series::line(
                    "MAP angle",
                    log.steps
                        .iter()
                        .map(|s| (tap(s), angle_360(s.map_angle_deg)))
                        .collect(),
                    PALETTE[2],
                )
                .markers(),
                Series::line(
                    "decision",
                    decided
                        .iter()
                        .map(|s| (tap(s), angle_360(s.map_angle_deg)))
                        .collect(),
                    PALETTE[0],
                )
                .markers(),
            ],
            y_range: Some((0.0, 360.0)),
            ..Default::default()
        },
        Chart {
            title: "MAP radial location r_est (eq. 4)".into(),
            x_label: "tap".into(),
            y_label: "radial (mm)".into(),
            series: vec![
                Series::line(
                    "true signed distance",
                    log.steps
                        .iter()
                        .filter_map(|s| s.truth.map(|t| (tap(s), t.signed_distance_mm)))
                        .collect(),
                    BLACK_LINE,
                ),
                Series::line(
                    "r_est",
                    log.steps
                        .iter()
                        .map(|s| (tap(s), s.radial_estimate_mm))
                        .collect(),
                    PALETTE[2],
                ),
                Series::line(
                    "decision",
                    decided
                        .iter()
                        .map(|s| (tap(s), s.radial_estimate_mm))
                        .collect(),
                    PALETTE[0],
                )
                .markers(),
            ],
            ..Default::default()
        },
    ];
    figures.push(write(
        run_dir,
        "belief",
        "belief evolution per tap: angle-marginal maximum vs threshold, MAP angle, MAP radial location",
        (1000, 1000),
        &stack(&belief, 1),
    )?);

    if log.decisions.iter().any(|d| d.angle_error_deg.is_some()) {
        let index = |k: usize| k as f64 + 1.0;
        let per_decision = |f: fn(&DecisionRecord) -> Option<f64>, forced: bool| {
            log.decisions
                .iter()
                .enumerate()
                .filter(|(_, d)| d.forced == forced)
                .filter_map(|(k, d)| f(d).map(|v| (index(k), v)))
                .collect::<Vec<_>>()
        };
        let all = |f: fn(&DecisionRecord) -> Option<f64>| {
            log.decisions
                .iter()
                .enumerate()
                .filter_map(|(k, d)| f(d).map(|v| (index(k), v)))
                .collect::<Vec<_>>()
        };
        let angle = |d: &DecisionRecord| d.angle_error_deg;
        let radial = |d: &DecisionRecord| d.radial_error_mm;
        let errors = [
            Chart {
                title: "angle error per decision".into(),
                x_label: "decision".into(),
                y_label: "|θ − true tangent| (deg)".into(),
                series: vec![
                    Series::line("error", all(angle), PALETTE[7]),
                    Series::line("threshold decision", per_decision(angle, false), PALETTE[2])
                        .markers(),
                    Series::line("forced decision", per_decision(angle, true), PALETTE[0])
                        .markers(),
                ],
                ..Default::default()
            },
            Chart {
                title: "radial error per decision".into(),
                x_label: "decision".into(),
                y_label: "|r_est − true distance| (mm)".into(),
                series: vec![
                    Series::line("error", all(radial), PALETTE[7]),
                    Series::line(
                        "threshold decision",
                        per_decision(radial, false),
                        PALETTE[2],
                    )
                    .markers(),
                    Series::line("forced decision", per_decision(radial, true), PALETTE[0])
                        .markers(),
                ],
                ..Default::default()
            },
        ];
        figures.push(write(
            run_dir,
            "errors",
            "angle and radial error of every decision against the true outline",
            (1000, 700),
            &stack(&errors, 1),
        )?);
    }
    Ok(figures)
}

/// The `manipulate` figures: trajectory, belief evolution and (with ground truth) errors.
pub fn manipulate_figures(
    log: &ManipulateLog,
    run_dir: &Path,
) -> Result<Vec<RunFigure>, ExperimentError> {
    let steps = &log.steps;
    let mut figures = Vec::new();
    let truth: Vec<(f64, f64)> = steps
        .iter()
        .filter_map(|s| s.true_mm.map(|x| (s.t_s, x)))
        .collect();
    let mut series = vec![
        Series::line(
            "target x_traj(t)",
            steps.iter().map(|s| (s.t_s, s.target_mm)).collect(),
            BLACK_LINE,
        ),
        Series::line("true", truth.clone(), PALETTE[1]),
        Series::line(
            "estimated x_est (MAP)",
            steps.iter().map(|s| (s.t_s, s.believed_mm)).collect(),
            PALETTE[0],
        )
        .dashed(),
    ];
    let disturbance_line = |series: &[Series]| {
        log.disturbance.map(|d| {
            let (lo, hi) = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            Series::line(
                format!("disturbance {:+} mm", d.mm),
                vec![(d.at_s, lo), (d.at_s, hi)],
                PALETTE[7],
            )
            .dashed()
        })
    };
    if let Some(line) = disturbance_line(&series) {
        series.push(line);
    }
    let title = match log.alpha {
        Some(a) => format!("trajectory following, α = {a}"),
        None => "trajectory following".to_string(),
    };
    let trajectory = Chart {
        title,
        x_label: "time (s)".into(),
        y_label: "location (mm)".into(),
        series,
        ..Default::default()
    };
    figures.push(write(
        run_dir,
        "trajectory",
        "target trajectory x_traj(t), true and estimated location over time",
        (1000, 600),
        &trajectory,
    )?);

    let band = |pick: fn(&[f64; 2]) -> f64| {
        steps
            .iter()
            .filter_map(|s| s.credible_90_mm.as_ref().map(|c| (s.t_s, pick(c))))
            .collect::<Vec<_>>()
    };
    let mut location = vec![
        Series::line("true", truth.clone(), PALETTE[1]),
        Series::line(
            "MAP",
            steps.iter().map(|s| (s.t_s, s.believed_mm)).collect(),
            PALETTE[0],
        ),
        Series::line("90 % interval, lower", band(|c| c[0]), PALETTE[2]).dashed(),
        Series::line("90 % interval, upper", band(|c| c[1]), PALETTE[4]).dashed(),
    ];
    if let Some(line) = disturbance_line(&location) {
        location.push(line);
    }
    let belief = [
        Chart {
            title: "location posterior: MAP and 90 % credible interval".into(),
            x_label: "time (s)".into(),
            y_label: "location (mm)".into(),
            series: location,
            ..Default::default()
        },
        Chart {
            title: "probability of the MAP location class".into(),
            x_label: "time (s)".into(),
            y_label: "probability".into(),
            series: vec![Series::line(
                "P(x_est)",
                steps
                    .iter()
                    .filter_map(|s| s.map_probability.map(|p| (s.t_s, p)))
                    .collect(),
                PALETTE[3],
            )],
            y_range: Some((0.0, 1.05)),
            ..Default::default()
        },
    ];
    figures.push(write(
        run_dir,
        "belief",
        "belief evolution: MAP location with its 90 % credible interval, and its probability",
        (1000, 800),
        &stack(&belief, 1),
    )?);

    if !truth.is_empty() {
        let errors = Chart {
            title: "errors over time".into(),
            x_label: "time (s)".into(),
            y_label: "error (mm)".into(),
            series: vec![
                Series::line(
                    "tracking |true − target|",
                    steps
                        .iter()
                        .filter_map(|s| s.true_mm.map(|x| (s.t_s, (x - s.target_mm).abs())))
                        .collect(),
                    PALETTE[1],
                ),
                Series::line(
                    "perception |x_est − true|",
                    steps
                        .iter()
                        .filter_map(|s| s.true_mm.map(|x| (s.t_s, (s.believed_mm - x).abs())))
                        .collect(),
                    PALETTE[0],
                )
                .dashed(),
            ],
            ..Default::default()
        };
        figures.push(write(
            run_dir,
            "errors",
            "tracking error |true − target| and perception error |x_est − true| over time",
            (1000, 500),
            &errors,
        )?);
    }
    Ok(figures)
}

/// The `validate` figure: errors vs threshold and vs reaction time (angle/position Fig. 7).
pub fn validate_figures(
    result: &ValidationResult,
    run_dir: &Path,
) -> Result<Vec<RunFigure>, ExperimentError> {
    let mut rows = result.results.clone();
    rows.sort_by(|a, b| a.threshold.total_cmp(&b.threshold));
    let mode = format!("{:?}", result.mode).to_lowercase();
    let curve = ErrorCurve {
        markers: true,
        ..ErrorCurve::line(mode.clone(), &rows, PALETTE[2])
    };
    let charts = fig7_panels([mode.as_str(); 4], &[curve]);
    Ok(vec![write(
        run_dir,
        "errors",
        "mean angle and position errors vs decision threshold and vs reaction time (Fig. 7)",
        (1100, 850),
        &stack(&charts, 2),
    )?])
}

/// Per class: training taps (from the model's counts) and, with the training data, the mean
/// log-likelihood of the class's taps under its own histograms — eq. 7 with eq. 3's
/// `P_k(b|c) = (n_kc(b) + ε) / Σ_b n_kc(b)` — a cheap check of which classes the model knows
/// well (a low value marks a class whose taps spread over bins its own training rarely saw).
/// Taps of classes outside the model's grid are skipped.
pub fn class_summary(model: &HistogramModel, data: Option<&Dataset>) -> ClassSummary {
    let grid = model.grid();
    let (n_loc, n_id) = (grid.n_locations(), grid.n_identities());
    let n_samples = model.n_samples().max(1) as f64;
    let totals: Vec<f64> = (0..model.n_classes())
        .map(|c| model.counts(c, 0).iter().map(|&n| n as f64).sum())
        .collect();
    let taps = (0..n_loc)
        .map(|l| {
            (0..n_id)
                .map(|i| totals[grid.class_index(l, i)] / n_samples)
                .collect()
        })
        .collect();
    let own = data.filter(|d| d.n_dims() == model.n_dims()).map(|d| {
        let mut sum = vec![0.0; model.n_classes()];
        let mut count = vec![0usize; model.n_classes()];
        let eps = model.epsilon();
        for (t, tap) in d.taps().iter().enumerate() {
            let (l, i) = d.label(t);
            if l >= n_loc || i >= n_id {
                continue;
            }
            let c = grid.class_index(l, i);
            if totals[c] <= 0.0 {
                continue;
            }
            let mut ll = 0.0;
            for j in 0..tap.n_samples() {
                for (k, &v) in tap.sample(j).iter().enumerate() {
                    let n = model.counts(c, k)[model.bin(k, v)] as f64;
                    ll += ((n + eps) / totals[c]).ln();
                }
            }
            sum[c] += ll / (tap.n_samples() * tap.n_dims()).max(1) as f64;
            count[c] += 1;
        }
        (0..n_loc)
            .map(|l| {
                (0..n_id)
                    .map(|i| {
                        let c = grid.class_index(l, i);
                        if count[c] > 0 {
                            sum[c] / count[c] as f64
                        } else {
                            f64::NAN
                        }
                    })
                    .collect()
            })
            .collect()
    });
    ClassSummary {
        locations_mm: grid.locations_mm().to_vec(),
        identities_deg: grid.identities_deg().to_vec(),
        taps,
        own_class_loglik: own,
    }
}

/// The per-class summary behind the `train` figure; rows are locations, columns identities.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassSummary {
    pub locations_mm: Vec<f64>,
    pub identities_deg: Vec<f64>,
    /// Training taps per class.
    pub taps: Vec<Vec<f64>>,
    /// Mean own-class log-likelihood of the class's training taps (NaN: no taps).
    pub own_class_loglik: Option<Vec<Vec<f64>>>,
}

/// A heat map of `values[row][column]` over `columns` (x) and `rows` (y), white → red from the
/// smallest to the largest finite value; NaN cells are grey.
struct Heatmap<'a> {
    title: String,
    x_label: &'a str,
    y_label: &'a str,
    columns: &'a [f64],
    rows: &'a [f64],
    values: &'a [Vec<f64>],
}

fn cell_edges(centres: &[f64]) -> Vec<f64> {
    match centres.len() {
        0 => vec![0.0, 1.0],
        1 => vec![centres[0] - 0.5, centres[0] + 0.5],
        n => {
            let mut edges = Vec::with_capacity(n + 1);
            edges.push(centres[0] - (centres[1] - centres[0]) / 2.0);
            for w in centres.windows(2) {
                edges.push((w[0] + w[1]) / 2.0);
            }
            edges.push(centres[n - 1] + (centres[n - 1] - centres[n - 2]) / 2.0);
            edges
        }
    }
}

impl Drawing for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let (lo, hi) = self
            .values
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let xe = cell_edges(self.columns);
        let ye = cell_edges(self.rows);
        let (x0, x1) = (xe[0].min(xe[xe.len() - 1]), xe[0].max(xe[xe.len() - 1]));
        let (y0, y1) = (ye[0].min(ye[ye.len() - 1]), ye[0].max(ye[ye.len() - 1]));
        let uniform = lo.is_finite() && hi - lo <= 1e-12 * lo.abs().max(1.0);
        let span = hi - lo;
        let title = if uniform {
            format!("{} (all {})", self.title, plot::tick_label(lo, lo.abs()))
        } else if lo.is_finite() {
            format!(
                "{} (white {} → red {})",
                self.title,
                plot::tick_label(lo, span),
                plot::tick_label(hi, span)
            )
        } else {
            self.title.clone()
        };
        let (x_span, y_span) = (x1 - x0, y1 - y0);
        let size = plot::caption_size(&title, a.dim_in_pixel().0).min(16);
        let mut ctx = ChartBuilder::on(a)
            .caption(title, (FONT, size))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        ctx.configure_mesh()
            .disable_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_label_formatter(&|v| plot::tick_label(*v, x_span))
            .y_label_formatter(&|v| plot::tick_label(*v, y_span))
            .label_style((FONT, 12))
            .draw()
            .map_err(|x| e(&x))?;
        let span = (hi - lo).max(1e-12);
        let mut cells = Vec::new();
        for (r, row) in self.values.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                if c + 1 >= xe.len() || r + 1 >= ye.len() {
                    continue;
                }
                let color = if v.is_finite() {
                    heat(if uniform { 0.5 } else { (v - lo) / span })
                } else {
                    RGBColor(200, 200, 200)
                };
                cells.push(Rectangle::new(
                    [(xe[c], ye[r]), (xe[c + 1], ye[r + 1])],
                    color.filled(),
                ));
            }
        }
        ctx.draw_series(cells).map_err(|x| e(&x))?;
        Ok(())
    }
}

struct Row<'a> {
    maps: Vec<Heatmap<'a>>,
}

impl Drawing for Row<'_> {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        for (area, m) in a
            .split_evenly((1, self.maps.len().max(1)))
            .iter()
            .zip(&self.maps)
        {
            m.draw(area)?;
        }
        Ok(())
    }
}

/// The tap count shared by every class, when they all have the same.
fn uniform_count(taps: &[Vec<f64>]) -> Option<u64> {
    let mut counts = taps.iter().flatten().filter(|v| v.is_finite());
    let first = *counts.next()?;
    counts.all(|&v| v == first).then_some(first.round() as u64)
}

/// The `train` figure: per-class training taps and own-class log-likelihood ([`class_summary`]).
pub fn train_figures(
    model: &HistogramModel,
    data: Option<&Dataset>,
    run_dir: &Path,
) -> Result<Vec<RunFigure>, ExperimentError> {
    let s = class_summary(model, data);
    let title = "per class: training taps and mean own-class log-likelihood of the training taps";
    // The same number of taps in every class (a simulated or planned collection) is one number,
    // not a solid block of colour: it goes into the log-likelihood map's title instead.
    let taps_per_class = uniform_count(&s.taps);
    let figure = if s.identities_deg.len() > 1 {
        let mut maps = Vec::new();
        if taps_per_class.is_none() || s.own_class_loglik.is_none() {
            maps.push(Heatmap {
                title: "training taps".into(),
                x_label: "edge angle (deg)",
                y_label: "location (mm)",
                columns: &s.identities_deg,
                rows: &s.locations_mm,
                values: &s.taps,
            });
        }
        if let Some(own) = &s.own_class_loglik {
            maps.push(Heatmap {
                title: match taps_per_class {
                    Some(n) => format!("own-class log-likelihood, {n} taps per class"),
                    None => "own-class log-likelihood".into(),
                },
                x_label: "edge angle (deg)",
                y_label: "location (mm)",
                columns: &s.identities_deg,
                rows: &s.locations_mm,
                values: own,
            });
        }
        let width = 600 * maps.len() as u32;
        write(run_dir, "classes", title, (width, 600), &Row { maps })?
    } else {
        let column = |rows: &[Vec<f64>]| -> Vec<(f64, f64)> {
            s.locations_mm
                .iter()
                .zip(rows)
                .map(|(&x, r)| (x, r.first().copied().unwrap_or(f64::NAN)))
                .collect()
        };
        let mut charts = vec![Chart {
            title: "training taps per location class".into(),
            x_label: "location (mm)".into(),
            y_label: "taps".into(),
            series: vec![Series::line("taps", column(&s.taps), PALETTE[2])],
            ..Default::default()
        }];
        if let Some(own) = &s.own_class_loglik {
            charts.push(Chart {
                title: "mean own-class log-likelihood".into(),
                x_label: "location (mm)".into(),
                y_label: "log-likelihood".into(),
                series: vec![Series::line("own class", column(own), PALETTE[0])],
                ..Default::default()
            });
        }
        write(run_dir, "classes", title, (1000, 700), &stack(&charts, 1))?
    };
    Ok(vec![figure])
}

#[cfg(test)]
mod tests {
    use super::*;
    use activetouch_perception::{ClassGrid, HistogramConfig, Tap};
    use rand::{Rng, SeedableRng};

    fn small_dataset() -> Dataset {
        let grid = ClassGrid::regular(0.0, 1.0, 3, 0.0, 90.0, 2).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut taps, mut loc, mut id) = (Vec::new(), Vec::new(), Vec::new());
        for l in 0..3 {
            for i in 0..2 {
                for _ in 0..(2 + l) {
                    let values: Vec<f32> = (0..4 * 3)
                        .map(|_| (l * 2 + i) as f32 + rng.random_range(0.0..0.5f32))
                        .collect();
                    taps.push(Tap::new(4, 3, values).unwrap());
                    loc.push(l);
                    id.push(i);
                }
            }
        }
        Dataset::new(grid, taps, loc, id, Default::default()).unwrap()
    }

    #[test]
    fn own_class_loglik_matches_the_model() {
        let data = small_dataset();
        let model = HistogramModel::train(&data, &HistogramConfig::default()).unwrap();
        let s = class_summary(&model, Some(&data));
        // Taps per class come back from the counts: 2, 3, 4 per location.
        assert_eq!(s.taps, vec![vec![2.0, 2.0], vec![3.0, 3.0], vec![4.0, 4.0]]);
        let own = s.own_class_loglik.unwrap();
        for (l, row) in own.iter().enumerate() {
            for (i, &got) in row.iter().enumerate() {
                let c = model.grid().class_index(l, i);
                let idx = data.indices_of_class(l, i);
                let want: f64 = idx
                    .iter()
                    .map(|&t| model.log_likelihood(&data.taps()[t]).unwrap()[c])
                    .sum::<f64>()
                    / idx.len() as f64;
                // The model stores its deltas in f32 (within 1e-6 of the f64 definition).
                assert!((got - want).abs() < 1e-6, "{l},{i}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn train_figure_is_written_and_decodes() {
        let data = small_dataset();
        let model = HistogramModel::train(&data, &HistogramConfig::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let figs = train_figures(&model, Some(&data), dir.path()).unwrap();
        assert_eq!(figs.len(), 1);
        assert_eq!(figs[0].size_px, [1200, 600]);
        for f in &figs[0].files {
            assert!(dir.path().join(f).is_file(), "{}", f.display());
        }
        let svg = std::fs::read_to_string(dir.path().join("figures/classes.svg")).unwrap();
        assert!(svg.contains("own-class log-likelihood"));
    }

    #[test]
    fn validate_figure_from_a_result() {
        let json = serde_json::json!({
            "mode": "passive", "seed": 1, "iterations": 10, "max_taps": 50,
            "target_location_mm": null,
            "results": [
                {"threshold": 0.9, "mean_angle_error_deg": 2.0, "mean_position_error_mm": 0.3,
                 "mean_reaction_time_taps": 4.0, "capped_trials": 0, "iterations": 10},
                {"threshold": 0.5, "mean_angle_error_deg": 5.0, "mean_position_error_mm": 0.8,
                 "mean_reaction_time_taps": 1.5, "capped_trials": 0, "iterations": 10}
            ]
        });
        let result: ValidationResult = serde_json::from_value(json).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let figs = validate_figures(&result, dir.path()).unwrap();
        assert_eq!(figs[0].name, "errors");
        assert_eq!(
            decoded_png_size(&dir.path().join("figures/errors.png")).unwrap(),
            [1100, 850]
        );
    }

    fn follow_log() -> serde_json::Value {
        let truth = |x: f64| {
            serde_json::json!({
            "signed_distance_mm": x - 20.0, "tangent_deg": 90.0, "nearest_mm": [20.0, 0.0]})
        };
        let steps: Vec<_> = (0..6)
            .map(|k| {
                serde_json::json!({
                "tap": k, "commanded_mm": [21.0, k as f64], "sensor_mm": [21.0, k as f64],
                "radial_estimate_mm": 1.0, "map_angle_deg": 90.0, "confidence": 0.2 * k as f64,
                "believed_edge_mm": [20.0, k as f64], "decided": k % 3 == 2,
                "move_mm": [0.0, 1.0], "truth": truth(21.0)})
            })
            .collect();
        let decisions: Vec<_> = [2, 5]
            .iter()
            .map(|&k| {
                serde_json::json!({
                "tap": k, "sensor_mm": [21.0, k as f64], "angle_deg": 90.0, "probability": 0.9,
                "radial_estimate_mm": 1.0, "taps": 3, "forced": k == 5, "truth": truth(21.0),
                "angle_error_deg": 0.0, "radial_error_mm": 0.0})
            })
            .collect();
        serde_json::json!({
            "object": "disk", "config": {"threshold": 0.5},
            "outline_mm": [[20.0, 0.0], [0.0, 20.0], [-20.0, 0.0], [0.0, -20.0]],
            "decisions": decisions, "steps": steps, "status": "closed"
        })
    }

    #[test]
    fn follow_figures_from_a_log() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.json");
        std::fs::write(&path, follow_log().to_string()).unwrap();
        let figs = figures_for_run("follow", &path, None, dir.path()).unwrap();
        let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["trajectory", "belief", "errors"]);
        for f in &figs {
            let png = dir.path().join(&f.files[1]);
            assert_eq!(decoded_png_size(&png).unwrap(), f.size_px);
        }
        let svg = std::fs::read_to_string(dir.path().join("figures/belief.svg")).unwrap();
        assert!(svg.contains("threshold"));
        // Without ground truth there is no error figure.
        let mut log = follow_log();
        for d in log["decisions"].as_array_mut().unwrap() {
            d["angle_error_deg"] = serde_json::Value::Null;
        }
        let log: FollowLog = serde_json::from_value(log).unwrap();
        let figs = follow_figures(&log, dir.path()).unwrap();
        assert_eq!(figs.len(), 2);
    }

    #[test]
    fn manipulate_figures_from_a_log() {
        let steps: Vec<_> = (0..5)
            .map(|k| {
                serde_json::json!({
                "t_s": k as f64, "target_mm": 40.0 + k as f64, "commanded_mm": 40.0,
                "believed_mm": 40.0, "true_mm": 41.0, "move_classes": 1,
                "map_probability": 0.5, "credible_90_mm": [39.0, 42.0]})
            })
            .collect();
        let log: ManipulateLog = serde_json::from_value(serde_json::json!({
            "alpha": 0.5, "disturbance": {"mm": 20.0, "at_s": 2.0}, "steps": steps
        }))
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let figs = manipulate_figures(&log, dir.path()).unwrap();
        let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["trajectory", "belief", "errors"]);
        let svg = std::fs::read_to_string(dir.path().join("figures/trajectory.svg")).unwrap();
        assert!(svg.contains("disturbance"));
    }

    #[test]
    fn a_log_without_steps_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.json");
        std::fs::write(&path, "{\"status\": \"closed\"}").unwrap();
        let err = figures_for_run("follow", &path, None, dir.path()).unwrap_err();
        assert!(err.to_string().contains("run.json"), "{err}");
        assert!(figures_for_run("likelihood", &path, None, dir.path())
            .unwrap()
            .is_empty());
    }
}
