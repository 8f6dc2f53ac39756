//! TacTip pin detection: bright pin tips on the dark membrane inside the dome.
//!
//! The detector is a few linear passes over the frame, with all buffers reused between frames:
//! 1. ([`PinDetector::find_dome`], usually once per session) Otsu threshold of the whole frame, a
//!    flood fill of the bright pixels connected to the frame border (the background outside the
//!    dome and LED glints on its rim), and the moments of what is left give the dome as an
//!    ellipse. Pins are searched only inside that ellipse shrunk by a rim margin.
//! 2. An integral image over the dome's bounding box gives each pixel's local background (box
//!    mean); a pixel is "pin" when it exceeds that by a threshold. This adaptive threshold makes the
//!    detector robust to illumination gradients and vignetting.
//! 3. Run-length connected components (8-connected, union–find on runs) accumulate, per blob, the
//!    area, bounding box and the background-subtracted intensity moments, giving a sub-pixel
//!    weighted centroid.
//! 4. Blobs are rejected by area, aspect ratio, fill ratio and contrast.

use crate::HalError;
use serde::{Deserialize, Serialize};

/// Tunable parameters of the detector. The defaults suit a 640×480 TacTip camera frame with pins
/// of 5–12 px diameter on a 12–20 px pitch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Side of the square window for the local background mean (px, odd, ≥ 3).
    pub background_window_px: usize,
    /// A pixel is part of a pin when it exceeds its local background by this many gray levels.
    pub threshold: f32,
    /// Smallest and largest blob areas accepted as pins (px).
    pub min_area_px: usize,
    pub max_area_px: usize,
    /// Largest bounding-box aspect ratio (long side / short side) of a pin.
    pub max_aspect: f32,
    /// Smallest fraction of the bounding box a pin fills (a disc fills π/4 ≈ 0.79).
    pub min_fill: f32,
    /// Smallest peak excess over the local background (gray levels).
    pub min_contrast: f32,
    /// Fraction of the dome radius next to its rim where nothing is accepted (LED glints, edge).
    /// On the real 331-pin frame the outermost pins lie at 0.81 of the dome radius and the rim
    /// reflections start at 0.89; the default (0.14) accepts up to 0.86.
    pub rim_margin: f32,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            background_window_px: 21,
            threshold: 20.0,
            min_area_px: 6,
            max_area_px: 600,
            max_aspect: 2.2,
            min_fill: 0.4,
            min_contrast: 35.0,
            rim_margin: 0.14,
        }
    }
}

impl DetectorConfig {
    pub fn validate(&self) -> Result<(), HalError> {
        let bad = |m: String| Err(HalError::Config(m));
        if self.background_window_px < 3 || self.background_window_px.is_multiple_of(2) {
            return bad(format!(
                "background_window_px must be odd and at least 3, got {}",
                self.background_window_px
            ));
        }
        if !(self.threshold.is_finite() && self.threshold >= 0.0) {
            return bad(format!("threshold must be ≥ 0, got {}", self.threshold));
        }
        if self.min_area_px == 0 || self.min_area_px > self.max_area_px {
            return bad(format!(
                "need 1 ≤ min_area_px ≤ max_area_px, got {}..{}",
                self.min_area_px, self.max_area_px
            ));
        }
        if !(self.max_aspect.is_finite() && self.max_aspect >= 1.0) {
            return bad(format!("max_aspect must be ≥ 1, got {}", self.max_aspect));
        }
        if !(0.0..=1.0).contains(&self.min_fill) {
            return bad(format!("min_fill must be in [0, 1], got {}", self.min_fill));
        }
        if !(self.min_contrast.is_finite() && self.min_contrast >= 0.0) {
            return bad(format!(
                "min_contrast must be ≥ 0, got {}",
                self.min_contrast
            ));
        }
        if !(0.0..0.9).contains(&self.rim_margin) {
            return bad(format!(
                "rim_margin must be in [0, 0.9), got {}",
                self.rim_margin
            ));
        }
        Ok(())
    }
}

/// The sensor's dome in the image: an ellipse from the moments of the dark region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dome {
    /// Centre (px).
    pub center_x: f32,
    pub center_y: f32,
    /// Equivalent radius `sqrt(area / π)` (px).
    pub radius_px: f32,
    /// Covariance of the region's pixel coordinates (xx, xy, yy), px². A filled ellipse with
    /// semi-axes a, b has variances a²/4 and b²/4 along its axes.
    pub cov: [f32; 3],
}

impl Dome {
    /// Squared "normalised radius": 1 on the rim, 0 at the centre.
    pub fn normalised_radius2(&self, x: f32, y: f32) -> f32 {
        let [sxx, sxy, syy] = self.cov;
        let det = sxx * syy - sxy * sxy;
        let (dx, dy) = (x - self.center_x, y - self.center_y);
        (syy * dx * dx - 2.0 * sxy * dx * dy + sxx * dy * dy) / det / 4.0
    }

    /// Whether `(x, y)` lies inside the dome shrunk by `margin` (a fraction of its radius).
    pub fn contains(&self, x: f32, y: f32, margin: f32) -> bool {
        let s = 1.0 - margin;
        self.normalised_radius2(x, y) <= s * s
    }

    /// Horizontal extent `[x0, x1]` of the shrunk ellipse at row `y`, if the row meets it.
    fn row_extent(&self, y: f32, margin: f32) -> Option<(f32, f32)> {
        let [sxx, sxy, syy] = self.cov;
        let det = sxx * syy - sxy * sxy;
        let s = 1.0 - margin;
        // syy dx² − 2 sxy dy dx + sxx dy² ≤ 4 det s²
        let (a, b, c) = (
            syy,
            -2.0 * sxy * (y - self.center_y),
            sxx * (y - self.center_y).powi(2) - 4.0 * det * s * s,
        );
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 || a <= 0.0 {
            return None;
        }
        let r = disc.sqrt();
        Some((
            self.center_x + (-b - r) / (2.0 * a),
            self.center_x + (-b + r) / (2.0 * a),
        ))
    }

    /// Vertical extent of the shrunk ellipse.
    fn y_extent(&self, margin: f32) -> (f32, f32) {
        let h = 2.0 * (1.0 - margin) * self.cov[2].sqrt();
        (self.center_y - h, self.center_y + h)
    }

    fn is_valid(&self) -> bool {
        let [sxx, sxy, syy] = self.cov;
        [self.center_x, self.center_y, self.radius_px, sxx, sxy, syy]
            .iter()
            .all(|v| v.is_finite())
            && sxx > 0.0
            && syy > 0.0
            && sxx * syy - sxy * sxy > 0.0
    }
}

/// Largest frame the detector accepts: its integral image is 32-bit.
pub const MAX_PIXELS: usize = 16_000_000;

/// Re-centring passes per pin (see `detect_in_dome`); one already reaches the sub-pixel budget.
const REFINE_ITERATIONS: usize = 1;

/// One detected pin: sub-pixel centre (px, pixel centres at integers) and blob statistics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pin {
    pub x: f32,
    pub y: f32,
    /// Pixels in the blob.
    pub area_px: u32,
    /// Peak excess over the local background (gray levels).
    pub contrast: f32,
}

#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32, // exclusive
    area: u32,
    sw: f64,
    swx: f64,
    swy: f64,
    max_w: f32,
}

#[derive(Debug, Clone, Copy)]
struct Blob {
    area: u32,
    sw: f64,
    swx: f64,
    swy: f64,
    max_w: f32,
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

/// The pin detector with its reusable buffers. Not shared between threads; make one per camera.
#[derive(Debug, Clone)]
pub struct PinDetector {
    config: DetectorConfig,
    dome: Option<Dome>,
    integral: Vec<u32>,
    runs: Vec<Run>,
    parent: Vec<u32>,
    blobs: Vec<Blob>,
    blob_of_root: Vec<u32>,
    areas: Vec<u32>,
}

impl PinDetector {
    pub fn new(config: DetectorConfig) -> Result<Self, HalError> {
        config.validate()?;
        Ok(Self {
            config,
            dome: None,
            integral: Vec::new(),
            runs: Vec::new(),
            parent: Vec::new(),
            blobs: Vec::new(),
            blob_of_root: Vec::new(),
            areas: Vec::new(),
        })
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// The fixed dome used for every frame, if set (see [`PinDetector::set_dome`]).
    pub fn dome(&self) -> Option<&Dome> {
        self.dome.as_ref()
    }

    /// Fixes the dome for all following frames (the camera does not move relative to the dome),
    /// which skips dome finding; `None` finds it in every frame again.
    pub fn set_dome(&mut self, dome: Option<Dome>) {
        self.dome = dome;
    }

    /// Finds the dome: the dark region not connected to the frame border through bright pixels.
    pub fn find_dome(&self, frame: &super::GrayFrame) -> Result<Dome, HalError> {
        let (w, h) = (frame.width(), frame.height());
        let px = frame.pixels();
        let mut hist = [0u32; 256];
        for &p in px {
            hist[p as usize] += 1;
        }
        let lo = hist.iter().position(|&c| c > 0).unwrap_or(0);
        let hi = hist.iter().rposition(|&c| c > 0).unwrap_or(0);
        if hi - lo < 20 {
            return Err(HalError::BlankFrame(format!(
                "gray levels span only {lo}..{hi}: no dome or pins visible"
            )));
        }
        let t = otsu(&hist) as u8;
        // Flood fill the bright pixels reachable from the border.
        let mut outside = vec![false; w * h];
        let mut stack: Vec<usize> = Vec::new();
        let push = |i: usize, outside: &mut Vec<bool>, stack: &mut Vec<usize>| {
            if !outside[i] && px[i] > t {
                outside[i] = true;
                stack.push(i);
            }
        };
        for x in 0..w {
            push(x, &mut outside, &mut stack);
            push((h - 1) * w + x, &mut outside, &mut stack);
        }
        for y in 0..h {
            push(y * w, &mut outside, &mut stack);
            push(y * w + w - 1, &mut outside, &mut stack);
        }
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            if x > 0 {
                push(i - 1, &mut outside, &mut stack);
            }
            if x + 1 < w {
                push(i + 1, &mut outside, &mut stack);
            }
            if y > 0 {
                push(i - w, &mut outside, &mut stack);
            }
            if y + 1 < h {
                push(i + w, &mut outside, &mut stack);
            }
        }
        // Largest 4-connected component of the rest is the dome.
        let mut label = vec![0u32; w * h];
        let mut best = (0u64, 0u32);
        let mut next = 1u32;
        for start in 0..w * h {
            if outside[start] || label[start] != 0 {
                continue;
            }
            let mut count = 0u64;
            label[start] = next;
            stack.push(start);
            while let Some(i) = stack.pop() {
                count += 1;
                let (x, y) = (i % w, i / w);
                let mut visit = |j: usize| {
                    if !outside[j] && label[j] == 0 {
                        label[j] = next;
                        stack.push(j);
                    }
                };
                if x > 0 {
                    visit(i - 1);
                }
                if x + 1 < w {
                    visit(i + 1);
                }
                if y > 0 {
                    visit(i - w);
                }
                if y + 1 < h {
                    visit(i + w);
                }
            }
            if count > best.0 {
                best = (count, next);
            }
            next += 1;
        }
        let (area, id) = best;
        if (area as f64) < 0.02 * (w * h) as f64 {
            return Err(HalError::BlankFrame(format!(
                "no dark dome found (largest dark region has {area} of {} px)",
                w * h
            )));
        }
        let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0f64, 0f64, 0f64, 0f64, 0f64);
        for y in 0..h {
            for x in 0..w {
                if label[y * w + x] == id {
                    let (xf, yf) = (x as f64, y as f64);
                    sx += xf;
                    sy += yf;
                    sxx += xf * xf;
                    sxy += xf * yf;
                    syy += yf * yf;
                }
            }
        }
        let n = area as f64;
        let (cx, cy) = (sx / n, sy / n);
        let dome = Dome {
            center_x: cx as f32,
            center_y: cy as f32,
            radius_px: (n / std::f64::consts::PI).sqrt() as f32,
            cov: [
                (sxx / n - cx * cx) as f32,
                (sxy / n - cx * cy) as f32,
                (syy / n - cy * cy) as f32,
            ],
        };
        if !dome.is_valid() {
            return Err(HalError::BlankFrame("the dark region is degenerate".into()));
        }
        Ok(dome)
    }

    /// Detects the pins of one frame: in the fixed dome if set, else in the dome found in it.
    pub fn detect(&mut self, frame: &super::GrayFrame) -> Result<Vec<Pin>, HalError> {
        let mut out = Vec::new();
        self.detect_into(frame, &mut out)?;
        Ok(out)
    }

    /// As [`PinDetector::detect`], writing into `out` (cleared first) to avoid allocation.
    pub fn detect_into(
        &mut self,
        frame: &super::GrayFrame,
        out: &mut Vec<Pin>,
    ) -> Result<(), HalError> {
        if frame.width() * frame.height() > MAX_PIXELS {
            return Err(HalError::FrameSize(format!(
                "{} × {} px is larger than the detector supports ({MAX_PIXELS} px)",
                frame.width(),
                frame.height()
            )));
        }
        let dome = match self.dome {
            Some(d) => d,
            None => self.find_dome(frame)?,
        };
        self.detect_in_dome(frame, &dome, out);
        Ok(())
    }

    /// Detects pins inside `dome` (shrunk by the rim margin). Never fails: a frame without pins
    /// gives no pins.
    pub fn detect_in_dome(&mut self, frame: &super::GrayFrame, dome: &Dome, out: &mut Vec<Pin>) {
        out.clear();
        let cfg = self.config;
        let (w, h) = (frame.width(), frame.height());
        if w * h > MAX_PIXELS {
            return;
        }
        let px = frame.pixels();
        let half = cfg.background_window_px / 2;
        let (ey0, ey1) = dome.y_extent(cfg.rim_margin);
        let y_first = ey0.ceil().max(0.0) as usize;
        let y_last = (ey1.floor() as isize).min(h as isize - 1);
        if !dome.is_valid() || y_last < y_first as isize {
            return;
        }
        let y_last = y_last as usize;
        // Integral image over the rows and columns any window can reach.
        let c = dome.cov[0].sqrt() * 2.0 * (1.0 - cfg.rim_margin);
        let xa = (dome.center_x - c - 2.0).floor().max(0.0) as usize;
        let xb = ((dome.center_x + c + 2.0).ceil().max(0.0) as usize).min(w - 1);
        if xa > xb {
            return;
        }
        let ix0 = xa.saturating_sub(half);
        let ix1 = (xb + half).min(w - 1);
        let iy0 = y_first.saturating_sub(half);
        let iy1 = (y_last + half).min(h - 1);
        let iw = ix1 - ix0 + 2; // integral width (+1 for the zero column)
        let ih = iy1 - iy0 + 2;
        self.integral.clear();
        self.integral.resize(iw * ih, 0);
        for y in iy0..=iy1 {
            let row = &px[y * w + ix0..=y * w + ix1];
            let base = (y - iy0 + 1) * iw;
            let prev = (y - iy0) * iw;
            let mut acc = 0u32;
            for (k, &p) in row.iter().enumerate() {
                acc += p as u32;
                self.integral[base + k + 1] = self.integral[prev + k + 1] + acc;
            }
        }
        let integral = &self.integral;
        // Threshold + runs.
        self.runs.clear();
        let mut prev_start = 0usize;
        self.parent.clear();
        for y in y_first..=y_last {
            let Some((rx0, rx1)) = dome.row_extent(y as f32, cfg.rim_margin) else {
                continue;
            };
            let x_start = rx0.ceil().max(0.0) as usize;
            let x_end = (rx1.floor() as isize).min(w as isize - 1);
            if x_end < x_start as isize {
                continue;
            }
            let x_end = x_end as usize;
            let wy0 = y.saturating_sub(half).max(iy0);
            let wy1 = (y + half).min(iy1);
            let top = (wy0 - iy0) * iw;
            let bot = (wy1 - iy0 + 1) * iw;
            let rows_n = (wy1 - wy0 + 1) as u32;
            let row_px = &px[y * w..(y + 1) * w];
            let this_start = self.runs.len();
            let mut run: Option<Run> = None;
            let top_row = &integral[top..top + iw];
            let bot_row = &integral[bot..bot + iw];
            for (x, &g) in row_px.iter().enumerate().take(x_end + 1).skip(x_start) {
                let wx0 = if x >= ix0 + half { x - half - ix0 } else { 0 };
                let wx1 = (x + half).min(ix1) - ix0 + 1;
                let sum = bot_row[wx1] + top_row[wx0] - bot_row[wx0] - top_row[wx1];
                let count = rows_n * (wx1 - wx0) as u32;
                // g − sum/count > threshold, without a division per pixel.
                let diff = (g as u32 * count) as i32 - sum as i32;
                if (diff as f32) <= cfg.threshold * count as f32 {
                    if let Some(r) = run.take() {
                        self.runs.push(r);
                    }
                    continue;
                }
                let excess = diff as f32 / count as f32;
                {
                    let wgt = excess as f64;
                    let r = run.get_or_insert(Run {
                        y: y as u32,
                        x0: x as u32,
                        x1: x as u32,
                        area: 0,
                        sw: 0.0,
                        swx: 0.0,
                        swy: 0.0,
                        max_w: 0.0,
                    });
                    r.x1 = x as u32 + 1;
                    r.area += 1;
                    r.sw += wgt;
                    r.swx += wgt * x as f64;
                    r.swy += wgt * y as f64;
                    r.max_w = r.max_w.max(excess);
                }
            }
            if let Some(r) = run.take() {
                self.runs.push(r);
            }
            // Union with overlapping runs of the previous row (8-connectivity).
            for i in this_start..self.runs.len() {
                self.parent.push(i as u32);
            }
            let prev_end = this_start;
            let mut j = prev_start;
            for i in this_start..self.runs.len() {
                let r = self.runs[i];
                while j < prev_end && self.runs[j].x1 < r.x0 {
                    j += 1;
                }
                let mut k = j;
                while k < prev_end && self.runs[k].x0 <= r.x1 {
                    if self.runs[k].y + 1 == r.y {
                        union(&mut self.parent, i as u32, k as u32);
                    }
                    k += 1;
                }
            }
            prev_start = this_start;
        }
        // Roll runs up into blobs.
        self.blobs.clear();
        self.blob_of_root.clear();
        self.blob_of_root.resize(self.runs.len(), u32::MAX);
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            let r = self.runs[i];
            let b = if self.blob_of_root[root] == u32::MAX {
                self.blob_of_root[root] = self.blobs.len() as u32;
                self.blobs.push(Blob {
                    area: 0,
                    sw: 0.0,
                    swx: 0.0,
                    swy: 0.0,
                    max_w: 0.0,
                    x0: r.x0,
                    x1: r.x1,
                    y0: r.y,
                    y1: r.y,
                });
                self.blobs.last_mut().expect("just pushed")
            } else {
                &mut self.blobs[self.blob_of_root[root] as usize]
            };
            b.area += r.area;
            b.sw += r.sw;
            b.swx += r.swx;
            b.swy += r.swy;
            b.max_w = b.max_w.max(r.max_w);
            b.x0 = b.x0.min(r.x0);
            b.x1 = b.x1.max(r.x1);
            b.y0 = b.y0.min(r.y);
            b.y1 = b.y1.max(r.y);
        }
        // Shape and contrast tests.
        for b in &self.blobs {
            let bw = (b.x1 - b.x0) as f32;
            let bh = (b.y1 - b.y0 + 1) as f32;
            let aspect = bw.max(bh) / bw.min(bh);
            let fill = b.area as f32 / (bw * bh);
            if (b.area as usize) < cfg.min_area_px
                || (b.area as usize) > cfg.max_area_px
                || aspect > cfg.max_aspect
                || fill < cfg.min_fill
                || b.max_w < cfg.min_contrast
                || b.sw <= 0.0
            {
                continue;
            }
            let (mut cx, mut cy) = ((b.swx / b.sw) as f32, (b.swy / b.sw) as f32);
            // Refine: the weights above use each pixel's own local mean, which tilts across a
            // pin next to brighter or darker surroundings. Re-centre with one constant level per
            // pin (its local mean at the centre) in a disc around the estimate, which is
            // symmetric about the true centre.
            let radius = (b.area as f32 / std::f32::consts::PI).sqrt() + 1.5;
            let level = {
                let (x, y) = (cx.round() as usize, cy.round() as usize);
                let wy0 = y.saturating_sub(half).max(iy0);
                let wy1 = (y + half).min(iy1);
                let wx0 = x.saturating_sub(half).max(ix0) - ix0;
                let wx1 = (x + half).min(ix1) - ix0 + 1;
                let top = (wy0 - iy0) * iw;
                let bot = (wy1 - iy0 + 1) * iw;
                let sum = integral[bot + wx1] + integral[top + wx0]
                    - integral[bot + wx0]
                    - integral[top + wx1];
                sum as f32 / ((wy1 - wy0 + 1) * (wx1 - wx0)) as f32
            };
            for _ in 0..REFINE_ITERATIONS {
                let (mut sw, mut swx, mut swy) = (0f32, 0f32, 0f32);
                let x0 = (cx - radius).ceil().max(0.0) as usize;
                let x1 = ((cx + radius).floor().max(0.0) as usize).min(w - 1);
                let y0 = (cy - radius).ceil().max(0.0) as usize;
                let y1 = ((cy + radius).floor().max(0.0) as usize).min(h - 1);
                for y in y0..=y1 {
                    let dy = y as f32 - cy;
                    let row = &px[y * w..(y + 1) * w];
                    for (x, &g) in row.iter().enumerate().take(x1 + 1).skip(x0) {
                        let dx = x as f32 - cx;
                        let wgt = g as f32 - level;
                        if wgt > 0.0 && dx * dx + dy * dy <= radius * radius {
                            sw += wgt;
                            swx += wgt * dx;
                            swy += wgt * dy;
                        }
                    }
                }
                if sw <= 0.0 {
                    break;
                }
                cx += swx / sw;
                cy += swy / sw;
            }
            out.push(Pin {
                x: cx,
                y: cy,
                area_px: b.area,
                contrast: b.max_w,
            });
        }
        // Relative size test: reject blobs far from the typical pin size (noise specks, merges).
        if out.len() >= 8 {
            self.areas.clear();
            self.areas.extend(out.iter().map(|p| p.area_px));
            let mid = self.areas.len() / 2;
            let median = *self.areas.select_nth_unstable(mid).1 as f32;
            out.retain(|p| {
                let a = p.area_px as f32;
                a >= 0.25 * median && a <= 3.0 * median
            });
        }
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// Otsu's threshold of a 256-bin histogram (maximises between-class variance).
fn otsu(hist: &[u32; 256]) -> usize {
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0, mut best, mut best_t) = (0f64, 0f64, -1f64, 0usize);
    for (t, &c) in hist.iter().enumerate() {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = t;
        }
    }
    best_t
}
