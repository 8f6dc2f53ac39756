//! Figures with plotters, each written as SVG and PNG. The bundled DejaVu Sans
//! (`assets/DejaVuSans.ttf`, license beside it) is registered with plotters' ab_glyph backend, so
//! no system font is needed.

use crate::ExperimentError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();
const FAMILY: &str = "sans-serif";

fn ensure_font() {
    REGISTER.call_once(|| {
        // The font is bundled and valid; if registration failed, text would be missing from the
        // PNGs but the SVGs (which name the family) are unaffected.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Colours used for series, in order.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
];

/// One data series of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Draw markers instead of a line.
    pub markers: bool,
    pub dashed: bool,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            name: name.into(),
            points,
            color,
            markers: false,
            dashed: false,
        }
    }
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A chart: axes, series, optional log-x, optional equal aspect (for trajectories).
#[derive(Debug, Clone, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_x: bool,
    pub equal_aspect: bool,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Plot {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Something that can draw itself on any plotters backend.
pub trait Drawing {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Renders `drawing` to `<stem>.svg` and `<stem>.png` (`size` pixels).
pub fn render<D: Drawing>(
    stem: &Path,
    size: (u32, u32),
    drawing: &D,
) -> Result<(), ExperimentError> {
    let draw = |a: &DrawingArea<SVGBackend, Shift>| drawing.draw(a);
    let draw_png = |a: &DrawingArea<BitMapBackend, Shift>| drawing.draw(a);
    ensure_font();
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&svg, e))?;
        draw(&root).map_err(|e| plot_err(&svg, e))?;
        root.present().map_err(|e| plot_err(&svg, e))?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&png, e))?;
        draw_png(&root).map_err(|e| plot_err(&png, e))?;
        root.present().map_err(|e| plot_err(&png, e))?;
    }
    Ok(())
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(a, b) in &s.points {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
        y = (0.0, 1.0);
    }
    let pad = |r: (f64, f64)| {
        let w = (r.1 - r.0).abs().max(1e-9);
        (r.0 - 0.05 * w, r.1 + 0.05 * w)
    };
    (pad(x), pad(y))
}

/// A tick label with as many decimals as the axis needs and no more: `span` is the axis length;
/// ticks are about a tenth of it apart (`20`, not `20.0`; `0.12`, not `0.12000000000000001`).
pub fn tick_label(value: f64, span: f64) -> String {
    let step = (span.abs() / 10.0).max(f64::MIN_POSITIVE);
    let decimals = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    let text = format!("{value:.decimals$}");
    match text.trim_start_matches('-').trim_matches(['0', '.']) {
        "" => "0".into(),
        _ => text,
    }
}

/// A tick label on a log axis: two significant digits (`1e-5`, not `9.99999999e-06`; `0.001`).
pub fn log_tick_label(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    if (1e-3..1e5).contains(&value.abs()) {
        let digits = value.abs().log10().floor() as i32;
        let decimals = (1 - digits).max(0) as usize;
        let text = format!("{value:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        let text = format!("{value:.1e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        format!("{mantissa}e{exponent}")
    }
}

/// An axis that counts things (taps, decisions, steps): only whole-number ticks are labelled.
fn counts_things(label: &str) -> bool {
    let word = label.split_whitespace().next().unwrap_or("").to_lowercase();
    matches!(
        word.as_str(),
        "tap" | "taps" | "decision" | "decisions" | "step" | "steps" | "trial" | "trials"
    ) || label.to_lowercase().starts_with("number of")
}

/// Width in pixels of the legend column for these series (0 when none is named).
pub fn legend_width(series: &[Series], area_width: u32) -> u32 {
    let longest = series
        .iter()
        .map(|s| s.name.chars().count())
        .max()
        .unwrap_or(0);
    if longest == 0 {
        return 0;
    }
    ((longest as u32) * 7 + 40).clamp(80, (area_width as f64 * 0.4) as u32)
}

/// Charts narrower than this (pixels) have their legend below the plot instead of beside it.
const NARROW: u32 = 560;

fn legend_entry_width(series: &Series) -> u32 {
    series.name.chars().count() as u32 * 7 + 40
}

/// The legend entries laid out left to right in rows of `width`: (row, x) of each named one.
fn legend_layout(series: &[Series], width: u32) -> Vec<(u32, u32)> {
    let (mut row, mut x) = (0, 0);
    let mut places = Vec::new();
    for s in series.iter().filter(|s| !s.name.is_empty()) {
        let w = legend_entry_width(s);
        if x > 0 && x + w > width {
            (row, x) = (row + 1, 0);
        }
        places.push((row, x));
        x += w;
    }
    places
}

/// Height in pixels of the legend rows below a narrow chart (0 when no series is named).
fn legend_rows_height(series: &[Series], width: u32) -> u32 {
    legend_layout(series, width.saturating_sub(60))
        .last()
        .map_or(0, |&(row, _)| (row + 1) * 18 + 6)
}

/// The legend in rows below a narrow chart, starting under the plot's y axis.
fn draw_legend_rows<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let width = area.dim_in_pixel().0.saturating_sub(60);
    let named = series.iter().filter(|s| !s.name.is_empty());
    for (s, (row, x)) in named.zip(legend_layout(series, width)) {
        let (x, y) = (60 + x as i32, 9 + 18 * row as i32);
        if s.markers {
            area.draw(&Circle::new((x + 10, y), 3, s.color.filled()))
                .map_err(|x| e(&x))?;
        } else {
            legend_line(area, s, x, y)?;
        }
        area.draw(&Text::new(
            s.name.clone(),
            (x + 26, y - 7),
            (FAMILY, 12).into_font().color(&BLACK),
        ))
        .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// The caption's font size: 18 px unless the title needs smaller to fit `width`.
pub fn caption_size(title: &str, width: u32) -> u32 {
    let chars = title.chars().count().max(1) as f64;
    // Plotters' DejaVu Sans captions measure about 0.35 em per character (fig. 11's panel
    // titles); 0.5 leaves room for wide glyphs.
    ((width.saturating_sub(20) as f64 / (0.5 * chars)).floor() as u32).clamp(9, 18)
}

/// A 20 px sample of a series' line at (x, y): solid, or in dashes for a dashed series.
fn legend_line<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &Series,
    x: i32,
    y: i32,
) -> Result<(), String> {
    let style = series.color.stroke_width(2);
    let pieces: &[(i32, i32)] = if series.dashed {
        &[(0, 6), (10, 16)]
    } else {
        &[(0, 20)]
    };
    for &(a, b) in pieces {
        area.draw(&PathElement::new(vec![(x + a, y), (x + b, y)], style))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The legend, drawn in its own column right of the plot so that it never covers data.
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let mut y = 40;
    for s in series.iter().filter(|s| !s.name.is_empty()) {
        let color = s.color;
        if s.markers {
            area.draw(&Circle::new((14, y), 3, color.filled()))
                .map_err(|x| e(&x))?;
        } else {
            legend_line(area, s, 4, y)?;
        }
        area.draw(&Text::new(
            s.name.clone(),
            (30, y - 7),
            (FAMILY, 12).into_font().color(&BLACK),
        ))
        .map_err(|x| e(&x))?;
        y += 18;
    }
    Ok(())
}

/// Draws a chart into an area: the legend (if any series is named) in a column at its right,
/// tick labels rounded to the axis' scale, whole numbers only on axes that count things.
pub fn draw_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), String> {
    let (full_width, full_height) = area.dim_in_pixel();
    // A wide chart gets its legend in a column at the right; a narrow panel (several to a
    // figure) in rows below the plot, so that the plot keeps its width.
    let beside = full_width >= NARROW;
    let (area, legend_area) = if beside {
        let legend = legend_width(&chart.series, full_width);
        area.split_horizontally(full_width - legend)
    } else {
        let legend = legend_rows_height(&chart.series, full_width).min(full_height / 3);
        area.split_vertically(full_height - legend)
    };
    let ((mut x0, mut x1), (mut y0, mut y1)) = bounds(&chart.series);
    if chart.log_x {
        // Padding on a log axis is a factor: an additive one could reach 0 and stretch the
        // axis over decades without data.
        let positive = chart
            .series
            .iter()
            .flat_map(|s| &s.points)
            .map(|p| p.0)
            .filter(|x| x.is_finite() && *x > 0.0);
        let (lo, hi) = positive.fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        if lo.is_finite() {
            (x0, x1) = (lo / 1.25, hi * 1.25);
        }
    }
    if let Some(r) = chart.x_range {
        (x0, x1) = r;
    }
    if let Some(r) = chart.y_range {
        (y0, y1) = r;
    }
    if chart.equal_aspect {
        let (w, h) = area.dim_in_pixel();
        let (w, h) = (
            w.saturating_sub(80).max(1) as f64,
            h.saturating_sub(80).max(1) as f64,
        );
        let (sx, sy) = ((x1 - x0) / w, (y1 - y0) / h);
        let s = sx.max(sy);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1) = (cx - s * w / 2.0, cx + s * w / 2.0);
        (y0, y1) = (cy - s * h / 2.0, cy + s * h / 2.0);
    }
    let (x_span, y_span) = (x1 - x0, y1 - y0);
    let (x_counts, y_counts) = (counts_things(&chart.x_label), counts_things(&chart.y_label));
    let whole = |v: f64| (v - v.round()).abs() < 1e-9;
    let x_tick = move |v: &f64| {
        if x_counts && !whole(*v) {
            String::new()
        } else if x_counts {
            format!("{}", v.round())
        } else {
            tick_label(*v, x_span)
        }
    };
    let y_tick = move |v: &f64| {
        if y_counts && !whole(*v) {
            String::new()
        } else if y_counts {
            format!("{}", v.round())
        } else {
            tick_label(*v, y_span)
        }
    };
    let log_tick = |v: &f64| log_tick_label(*v);
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (plot_width, _) = area.dim_in_pixel();
    let mut builder = ChartBuilder::on(&area);
    builder
        .caption(
            &chart.title,
            (FAMILY, caption_size(&chart.title, plot_width)),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55);
    macro_rules! finish {
        ($ctx:expr, $x_format:expr) => {{
            let mut ctx = $ctx;
            ctx.configure_mesh()
                .x_desc(chart.x_label.as_str())
                .y_desc(chart.y_label.as_str())
                .x_label_formatter($x_format)
                .y_label_formatter(&y_tick)
                .label_style((FAMILY, 12))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(|x| e(&x))?;
            for s in &chart.series {
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(a, b)| a.is_finite() && b.is_finite() && (!chart.log_x || *a > 0.0))
                    .collect();
                let color = s.color;
                if s.markers {
                    ctx.draw_series(pts.iter().map(|&p| Circle::new(p, 2, color.filled())))
                        .map_err(|x| e(&x))?;
                } else if s.dashed {
                    ctx.draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))
                        .map_err(|x| e(&x))?;
                } else {
                    ctx.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(|x| e(&x))?;
                }
            }
        }};
    }
    if chart.log_x {
        let ctx = builder
            .build_cartesian_2d((x0.max(1e-9)..x1).log_scale(), y0..y1)
            .map_err(|x| e(&x))?;
        finish!(ctx, &log_tick);
    } else {
        let ctx = builder
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        finish!(ctx, &x_tick);
    }
    if beside {
        draw_legend(&legend_area, &chart.series)?;
    } else {
        draw_legend_rows(&legend_area, &chart.series)?;
    }
    Ok(())
}

impl Drawing for Chart {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw_chart(area, self)
    }
}

/// Writes one chart as SVG + PNG.
pub fn chart(stem: &Path, size: (u32, u32), chart: &Chart) -> Result<(), ExperimentError> {
    render(stem, size, chart)
}

struct Panels<'a> {
    columns: usize,
    charts: &'a [Chart],
}

impl Drawing for Panels<'_> {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let rows = self.charts.len().div_ceil(self.columns).max(1);
        let areas = a.split_evenly((rows, self.columns));
        for (area, c) in areas.iter().zip(self.charts) {
            draw_chart(area, c)?;
        }
        Ok(())
    }
}

/// Writes several charts side by side (`columns` per row) as SVG + PNG.
pub fn panels(
    stem: &Path,
    size: (u32, u32),
    columns: usize,
    charts: &[Chart],
) -> Result<(), ExperimentError> {
    render(
        stem,
        size,
        &Panels {
            columns: columns.max(1),
            charts,
        },
    )
}

/// A white → red colour for a value in [0, 1].
pub fn heat(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    RGBColor(255, (255.0 * (1.0 - v)) as u8, (255.0 * (1.0 - v)) as u8)
}

/// A polar "ring" plot (angle/position Fig. 6): `values[l][i]` drawn as the wedge at angle
/// `angles_deg[i]` and radius band `l`, coloured by `values / max_value`.
pub struct Ring<'a> {
    pub title: &'a str,
    pub angles_deg: &'a [f64],
    pub values: &'a [Vec<f64>],
    pub max_value: f64,
}

impl Drawing for Ring<'_> {
    fn draw<DB: DrawingBackend>(&self, a: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let mut ctx = ChartBuilder::on(a)
            .caption(
                self.title,
                (FAMILY, caption_size(self.title, a.dim_in_pixel().0)),
            )
            .margin(20)
            .build_cartesian_2d(-1.1f64..1.1, -1.1f64..1.1)
            .map_err(|x| e(&x))?;
        let n_bands = self.values.len().max(1);
        let n_id = self.angles_deg.len().max(1);
        let half = 180.0 / n_id as f64;
        let inner = 0.3;
        for (l, row) in self.values.iter().enumerate() {
            let r0 = inner + (1.0 - inner) * l as f64 / n_bands as f64;
            let r1 = inner + (1.0 - inner) * (l + 1) as f64 / n_bands as f64;
            for (i, &v) in row.iter().enumerate() {
                let c = self.angles_deg[i];
                let mut poly = Vec::new();
                for k in 0..=4 {
                    let t = (c - half + 2.0 * half * k as f64 / 4.0).to_radians();
                    poly.push((r0 * t.cos(), r0 * t.sin()));
                }
                for k in (0..=4).rev() {
                    let t = (c - half + 2.0 * half * k as f64 / 4.0).to_radians();
                    poly.push((r1 * t.cos(), r1 * t.sin()));
                }
                let color = heat(if self.max_value > 0.0 {
                    v / self.max_value
                } else {
                    0.0
                });
                ctx.draw_series(std::iter::once(Polygon::new(poly, color.filled())))
                    .map_err(|x| e(&x))?;
            }
        }
        ctx.draw_series(std::iter::once(Text::new(
            format!(
                "inner ring: first location class, outer: last; red = {:.0}",
                self.max_value
            ),
            (-1.05, -1.08),
            (FAMILY, 12),
        )))
        .map_err(|x| e(&x))?;
        Ok(())
    }
}

#[cfg(test)]
mod tick_tests {
    use super::*;

    #[test]
    fn tick_labels_have_the_decimals_the_axis_needs() {
        assert_eq!(tick_label(20.0, 180.0), "20");
        assert_eq!(tick_label(0.12000000000000001, 0.14), "0.12");
        assert_eq!(tick_label(-0.0, 10.0), "0");
        assert_eq!(tick_label(2.5, 5.0), "2.5");
        assert_eq!(log_tick_label(9.99999999e-06), "1e-5");
        assert_eq!(log_tick_label(0.001), "0.001");
        assert_eq!(log_tick_label(250.0), "250");
        assert_eq!(log_tick_label(0.0300000001), "0.03");
        assert!(counts_things("tap") && counts_things("decision"));
        assert!(!counts_things("angle (deg)"));
    }
}
