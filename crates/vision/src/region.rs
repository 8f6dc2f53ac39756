//! Region-growing segmentation of the organized cloud (exploration paper §III-C.2, Algorithm 1).
//!
//! Starting from seed pixels, a neighbouring pixel `p_j` of a region pixel `p_i` (8-connected in
//! the image) joins the region — and becomes a seed itself — when all three criteria hold:
//!
//! a) distance: `‖p_i − p_j‖ < d0 · ‖p_i‖`, d0 relative to the range of `p_i` from the camera;
//! b) curvature: `λ(p_j) < λ0` (curvature of the *candidate*, so growth terminates on the surface
//!    edge, as the paper's text says; its pseudocode's `λ(p_i)` would let one rim pixel in);
//! c) normals: `∠(n_i, n_j) < ϑ0` (normals are consistently oriented towards the camera, so the
//!    plain angle is used).
//!
//! **Units of d0.** The paper gives `d0 = 0.5` without a unit and says the distance criterion is
//! "for outliers". We read it as **0.5 % of the range** (distance from the camera) of the region
//! pixel — [`RegionParams::d0_percent_of_range`] — because of what the criterion must do:
//! - admit neighbouring pixels on the surface: a Kinect V2 pixel subtends 1/365.5 rad, so at range
//!   ρ neighbours lie ≈ ρ/365.5 apart on a fronto-parallel surface and 1/cos(incidence) times
//!   more on an inclined one (1.2 m, table at 40° elevation: 3.3 mm across, 5.1 mm along the
//!   viewing direction);
//! - refuse the occlusion jump at the far rim, where the table seen just past the top's edge lies
//!   `thickness / sin(elevation)` ≈ 15 mm behind it for a 10 mm object, and the flying pixels
//!   strewn across that gap — the "outliers". Without it top and table, both flat with parallel
//!   normals, join across the jump.
//!
//! 0.5 % of ρ is 1.8 pixel pitches: surfaces inclined up to ≈ 55° stay connected (diagonal
//! links on steeper ones are refused but 8-connectivity keeps the region whole), jumps of more
//! than two pixel footprints separate regions — at 1.2 m the threshold is 6 mm. Because pixel
//! footprints grow with range, a relative threshold serves the whole frame where a fixed one
//! cannot. The other readings fail: 0.5 m passes everything (the region leaks onto the table);
//! 0.5 cm refuses the 5.1 mm links of a noise-free top at 1.2 m (tested); 0.5 mm refuses all.

// `!(x < limit)` on purpose: it is also true for NaN, which must fail every criterion.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::cloud::OrganizedCloud;
use crate::error::{Result, VisionError};
use crate::normals::SurfaceNormals;
use serde::{Deserialize, Serialize};

/// The three membership criteria of Algorithm 1 and the acceptance rules of a region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegionParams {
    /// d0: maximum distance between a region pixel and a joining neighbour, in percent of the
    /// region pixel's range from the camera (paper 0.5; see the module docs).
    pub d0_percent_of_range: f64,
    /// λ0: maximum curvature `λ₀/(λ₀+λ₁+λ₂)` of a joining pixel (paper 0.1).
    pub curvature_max: f64,
    /// ϑ0: maximum angle between the normals of neighbouring pixels, degrees (paper 8°).
    pub normal_angle_max_deg: f64,
    /// Regions with fewer pixels are rejected as noise.
    pub min_region_pixels: usize,
    /// With automatic seeding: how many seeds to try (the largest closed region wins).
    pub max_seed_attempts: usize,
}

impl Default for RegionParams {
    fn default() -> Self {
        Self {
            d0_percent_of_range: 0.5,
            curvature_max: 0.1,
            normal_angle_max_deg: 8.0,
            min_region_pixels: 30,
            max_seed_attempts: 64,
        }
    }
}

impl RegionParams {
    fn validate(&self) -> Result<()> {
        let bad = |name, reason: &str| {
            Err(VisionError::Parameter {
                name,
                reason: reason.into(),
            })
        };
        if !(self.d0_percent_of_range.is_finite() && self.d0_percent_of_range > 0.0) {
            return bad("d0_percent_of_range", "must be a positive percentage");
        }
        if !(self.curvature_max > 0.0 && self.curvature_max <= 1.0) {
            return bad("curvature_max", "must be in (0, 1]");
        }
        if !(self.normal_angle_max_deg > 0.0 && self.normal_angle_max_deg <= 180.0) {
            return bad("normal_angle_max_deg", "must be in (0, 180]");
        }
        if self.max_seed_attempts == 0 {
            return bad("max_seed_attempts", "must be at least 1");
        }
        Ok(())
    }
}

/// A rectangle of pixels, `u0..u1` × `v0..v1` (exclusive ends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PixelRect {
    pub u0: usize,
    pub v0: usize,
    pub u1: usize,
    pub v1: usize,
}

impl std::fmt::Display for PixelRect {
    /// `u 10..20, v 5..15 px` (exclusive ends), in the words of `--roi U0,V0,U1,V1`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "u {}..{}, v {}..{} px",
            self.u0, self.u1, self.v0, self.v1
        )
    }
}

impl PixelRect {
    /// The central `fraction` of an image of the given size (e.g. 0.5 = the middle half).
    pub fn central(width: usize, height: usize, fraction: f64) -> Self {
        let f = fraction.clamp(0.0, 1.0);
        let (mw, mh) = (
            ((1.0 - f) * 0.5 * width as f64) as usize,
            ((1.0 - f) * 0.5 * height as f64) as usize,
        );
        Self {
            u0: mw,
            v0: mh,
            u1: width - mw,
            v1: height - mh,
        }
    }
}

/// Where region growing starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Seeds {
    /// Seeds from the lowest-curvature pixels inside `roi` (whole image if `None`): the
    /// lowest-curvature pixel, then the lowest-curvature pixel outside the regions grown so far,
    /// up to `max_seed_attempts` times; of the regions that close (do not touch the image border,
    /// unlike the table) and are large enough, the largest is returned.
    Auto { roi: Option<PixelRect> },
    /// Grow one region from all these `(u, v)` pixels.
    Pixels(Vec<(usize, usize)>),
}

/// A segmented region: a mask over the image.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    pub width: usize,
    pub height: usize,
    pub mask: Vec<bool>,
    pub pixel_count: usize,
    /// The seed pixels the region was grown from.
    pub seeds: Vec<(usize, usize)>,
}

impl Region {
    #[inline]
    pub fn contains(&self, u: isize, v: isize) -> bool {
        u >= 0
            && v >= 0
            && (u as usize) < self.width
            && (v as usize) < self.height
            && self.mask[v as usize * self.width + u as usize]
    }
    /// True when a region pixel lies on the image border (the region is cut by the frame).
    pub fn touches_border(&self) -> bool {
        let (w, h) = (self.width, self.height);
        (0..w).any(|u| self.mask[u] || self.mask[(h - 1) * w + u])
            || (0..h).any(|v| self.mask[v * w] || self.mask[v * w + w - 1])
    }
}

/// Algorithm 1 from the given seeds: every pixel added gets `label` in `labels`; pixels already
/// labelled (this region or earlier ones) are never added. Returns the region's pixels.
///
/// A pixel joins when *some* region neighbour admits it; that set (everything reachable from the
/// seeds along admitted links) does not depend on the order pixels are visited, so a stack
/// serves as well as the paper's queue.
fn grow(
    cloud: &OrganizedCloud,
    normals: &SurfaceNormals,
    params: &RegionParams,
    seeds: &[(usize, usize)],
    labels: &mut [u32],
    label: u32,
) -> Vec<u32> {
    let (w, h) = (cloud.width(), cloud.height());
    let d0_rel_sq = (params.d0_percent_of_range * 0.01).powi(2);
    let cos_max = params.normal_angle_max_deg.to_radians().cos();
    let pts = cloud.points();
    let nrm = &normals.normals;
    let mut pixels: Vec<u32> = Vec::new();
    let mut stack: Vec<u32> = Vec::new();
    for &(u, v) in seeds {
        let i = v * w + u;
        if labels[i] == 0 || labels[i] == INELIGIBLE {
            labels[i] = label;
            pixels.push(i as u32);
            stack.push(i as u32);
        }
    }
    // Neighbour offsets in the row-major image (8-connected); border pixels take the checked path.
    let wi = w as isize;
    let offsets: [isize; 8] = [1, wi + 1, wi, wi - 1, -1, -wi - 1, -wi, -wi + 1];
    const DU: [isize; 8] = [1, 1, 0, -1, -1, -1, 0, 1];
    const DV: [isize; 8] = [0, 1, 1, 1, 0, -1, -1, -1];
    while let Some(i) = stack.pop() {
        let i = i as usize;
        let (u, v) = (i % w, i / w);
        let interior = u > 0 && v > 0 && u + 1 < w && v + 1 < h;
        let (pi, ni) = (pts[i], nrm[i]);
        // Cloud in the camera frame: ‖p_i‖ is the range.
        let d0_sq = d0_rel_sq * (pi[0] * pi[0] + pi[1] * pi[1] + pi[2] * pi[2]);
        for k in 0..8 {
            if !interior {
                let (uj, vj) = (u as isize + DU[k], v as isize + DV[k]);
                if uj < 0 || vj < 0 || uj >= w as isize || vj >= h as isize {
                    continue;
                }
            }
            let j = (i as isize + offsets[k]) as usize;
            // Labelled already, or failing b) — the candidate's curvature (see `new_labels`).
            if labels[j] != 0 {
                continue;
            }
            // a) distance
            let pj = pts[j];
            let d2 = (pi[0] - pj[0]).powi(2) + (pi[1] - pj[1]).powi(2) + (pi[2] - pj[2]).powi(2);
            if !(d2 < d0_sq) {
                continue;
            }
            // c) normal angle
            let nj = nrm[j];
            if !(ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2] > cos_max) {
                continue;
            }
            labels[j] = label;
            pixels.push(j as u32);
            stack.push(j as u32);
        }
    }
    pixels
}

/// Label of the pixels that fail criterion b) (curvature ≥ λ0, or no normal): they can never
/// join a region, so one look at the label rejects them.
const INELIGIBLE: u32 = u32::MAX;

/// Labels before any region is grown: 0 (free) or [`INELIGIBLE`].
fn new_labels(normals: &SurfaceNormals, params: &RegionParams) -> Vec<u32> {
    normals
        .curvature
        .iter()
        .map(|&c| {
            if c < params.curvature_max {
                0
            } else {
                INELIGIBLE
            }
        })
        .collect()
}

/// The region mask of a pixel list.
fn region_of(w: usize, h: usize, pixels: &[u32], seeds: Vec<(usize, usize)>) -> Region {
    let mut mask = vec![false; w * h];
    for &i in pixels {
        mask[i as usize] = true;
    }
    Region {
        width: w,
        height: h,
        mask,
        pixel_count: pixels.len(),
        seeds,
    }
}

/// True when one of the pixels lies on the image border.
fn pixels_touch_border(w: usize, h: usize, pixels: &[u32]) -> bool {
    pixels.iter().any(|&i| {
        let (u, v) = (i as usize % w, i as usize / w);
        u == 0 || v == 0 || u + 1 == w || v + 1 == h
    })
}

/// Segments the surface region (Algorithm 1) that contains the seed(s). The region must close
/// inside the image: a region touching the image border is an error for given seeds and a reason
/// to try the next seed with automatic seeding.
pub fn grow_region(
    cloud: &OrganizedCloud,
    normals: &SurfaceNormals,
    params: &RegionParams,
    seeds: &Seeds,
) -> Result<Region> {
    params.validate()?;
    let (w, h) = (cloud.width(), cloud.height());
    if normals.width != w || normals.height != h {
        return Err(VisionError::Parameter {
            name: "normals",
            reason: format!(
                "normals are {}x{} but the cloud is {w}x{h}",
                normals.width, normals.height
            ),
        });
    }
    match seeds {
        Seeds::Pixels(list) => {
            if list.is_empty() {
                return Err(VisionError::Seed("no seed pixel given".into()));
            }
            for &(u, v) in list {
                if u >= w || v >= h {
                    return Err(VisionError::Seed(format!(
                        "seed ({u}, {v}) lies outside the {w}x{h} image"
                    )));
                }
                let i = v * w + u;
                if !normals.is_valid(i) {
                    return Err(VisionError::Seed(format!(
                        "seed ({u}, {v}) has no valid depth/normal"
                    )));
                }
                if !(normals.curvature[i] < params.curvature_max) {
                    return Err(VisionError::Seed(format!(
                        "seed ({u}, {v}) has curvature {:.3} ≥ λ0 = {}: not on a flat surface",
                        normals.curvature[i], params.curvature_max
                    )));
                }
            }
            let mut labels = new_labels(normals, params);
            let pixels = grow(cloud, normals, params, list, &mut labels, 1);
            check_closed(w, h, &pixels, params)?;
            Ok(region_of(w, h, &pixels, list.clone()))
        }
        Seeds::Auto { roi } => {
            let roi = roi.unwrap_or(PixelRect {
                u0: 0,
                v0: 0,
                u1: w,
                v1: h,
            });
            if roi.u0 >= roi.u1 || roi.v0 >= roi.v1 || roi.u1 > w || roi.v1 > h {
                return Err(VisionError::Seed(format!(
                    "region of interest ({roi}) is empty or outside the {w}x{h} image"
                )));
            }
            let mut candidates: Vec<(f64, usize)> = (roi.v0..roi.v1)
                .flat_map(|v| (roi.u0..roi.u1).map(move |u| v * w + u))
                .filter(|&i| normals.is_valid(i) && normals.curvature[i] < params.curvature_max)
                .map(|i| (normals.curvature[i], i))
                .collect();
            if candidates.is_empty() {
                return Err(VisionError::Seed(format!(
                    "no pixel in the region of interest ({roi}) has curvature below λ0 = {}",
                    params.curvature_max
                )));
            }
            candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            // Pixels of the regions grown so far carry their attempt's number (blocked for the
            // later ones).
            let mut labels = new_labels(normals, params);
            let mut reasons = Vec::new();
            let mut attempts = 0;
            let mut best: Option<((usize, usize), Vec<u32>)> = None;
            for &(_, i) in &candidates {
                if labels[i] != 0 {
                    continue;
                }
                if attempts == params.max_seed_attempts {
                    break;
                }
                attempts += 1;
                let seed = (i % w, i / w);
                let label = (attempts as u32).min(INELIGIBLE - 1);
                let pixels = grow(cloud, normals, params, &[seed], &mut labels, label);
                match check_closed(w, h, &pixels, params) {
                    Ok(()) => {
                        if best.as_ref().is_none_or(|b| pixels.len() > b.1.len()) {
                            best = Some((seed, pixels));
                        }
                    }
                    Err(e) => {
                        if reasons.len() < 4 {
                            reasons.push(format!("seed {seed:?}: {e}"));
                        }
                    }
                }
            }
            best.map(|(seed, pixels)| region_of(w, h, &pixels, vec![seed]))
                .ok_or_else(|| {
                    VisionError::RegionNotClosed(format!(
                    "no closed region from {attempts} automatic seed(s) in ({roi}) (give a seed or \
                     a tighter region of interest); first failures: {}",
                    reasons.join("; ")
                ))
                })
        }
    }
}

/// Algorithm 1 from the given seed pixels without the closure check (for inspecting a region
/// that leaks, e.g. onto the table). Seeds outside the image or without a normal are skipped.
pub fn grow_region_unchecked(
    cloud: &OrganizedCloud,
    normals: &SurfaceNormals,
    params: &RegionParams,
    seeds: &[(usize, usize)],
) -> Result<Region> {
    params.validate()?;
    let seeds: Vec<(usize, usize)> = seeds
        .iter()
        .copied()
        .filter(|&(u, v)| {
            u < cloud.width() && v < cloud.height() && normals.is_valid(v * cloud.width() + u)
        })
        .collect();
    let (w, h) = (cloud.width(), cloud.height());
    let mut labels = new_labels(normals, params);
    let pixels = grow(cloud, normals, params, &seeds, &mut labels, 1);
    Ok(region_of(w, h, &pixels, seeds))
}

fn check_closed(w: usize, h: usize, pixels: &[u32], params: &RegionParams) -> Result<()> {
    if pixels_touch_border(w, h, pixels) {
        return Err(VisionError::RegionNotClosed(format!(
            "the region of {} pixels reaches the image border",
            pixels.len()
        )));
    }
    if pixels.len() < params.min_region_pixels {
        return Err(VisionError::RegionNotClosed(format!(
            "the region has only {} pixels (< {})",
            pixels.len(),
            params.min_region_pixels
        )));
    }
    Ok(())
}
