//! PlanePCA surface normals and curvature (exploration paper §III-C.1, eq. 8).
//!
//! For each point `q`, the covariance of its neighbourhood `C = Σᵢ (pᵢ − p₀)(pᵢ − p₀)ᵀ` (p₀ the
//! neighbourhood centroid) is decomposed, `C vⱼ = λⱼ vⱼ` with `λ₀ ≤ λ₁ ≤ λ₂`; the normal is `v₀`
//! (least significant eigenvector) and the surface curvature (variation) is `λ₀ / (λ₀ + λ₁ + λ₂)`
//! ∈ [0, 1/3]. Normals are flipped to point towards the viewpoint, `n · (p_view − p) > 0`.
//!
//! Three neighbourhood searches:
//! - [`NeighbourSearch::WindowKnn`]: the organized k-nearest-neighbour search — the `k`
//!   valid pixels of the `(2h+1) × (2h+1)` image window nearest to the point in 3D;
//! - [`NeighbourSearch::Window`] (default): all the valid pixels of the
//!   `(2h+1) × (2h+1)` image window around the pixel (`k` ≤ (2h+1)², the image-neighbourhood
//!   approximation of the k nearest neighbours that organized clouds allow). Computed in constant
//!   time per pixel from running column sums of the first and second moments, so it meets the 30 ms
//!   frame budget on one core.
//! - [`NeighbourSearch::KdTree`]: the exact `k` nearest neighbours in 3D (query point included,
//!   as in PCL and Open3D) from a kiddo kd-tree, parallel over points with rayon.

// `!(x < limit)` on purpose: it is also true for NaN, which must fail every criterion.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::cloud::OrganizedCloud;
use crate::eigen::{smallest_eigenpair_upper, smallest_eigenpairs_upper_x2};
use crate::error::{Result, VisionError};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::num::NonZero;

/// How the neighbours of a point are found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NeighbourSearch {
    /// Valid pixels in the image window of half-width `half_width` (window side 2h+1).
    Window { half_width: usize },
    /// Organized k-nearest neighbours: the `k` valid pixels of the (2h+1)² image window nearest
    /// to the point in 3D (the point included) — the paper's k nearest neighbours, found through
    /// the image, so the neighbourhood does not reach across depth discontinuities.
    WindowKnn { half_width: usize, k: usize },
    /// The `k` nearest neighbours in 3D (including the point itself).
    KdTree { k: usize },
}

/// Parameters of [`estimate_normals`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalParams {
    pub search: NeighbourSearch,
    /// Points with fewer valid neighbours get no normal (NaN); at least 3.
    pub min_neighbours: usize,
    /// Viewpoint the normals are turned towards, in the cloud's frame (mm); the camera origin
    /// for a camera-frame cloud.
    pub viewpoint_mm: [f64; 3],
}

impl Default for NormalParams {
    /// All valid pixels of the 5 × 5 window (k ≤ 25), from running moment sums: at 1.2 m a Kinect
    /// V2 pixel spans ≈ 3.3 mm, so the patch is ≈ 16 mm across — wide enough to average the ≈ 1–2 mm
    /// axial noise to a few degrees of normal error. This is the default because it meets the
    /// 30 ms frame budget on one core; [`NeighbourSearch::WindowKnn`] (the 16 of the 25 nearest in
    /// 3D, closer to the paper's k nearest neighbours, ≈ 4× slower) keeps neighbourhoods from
    /// reaching across depth jumps — with the window, the jump at a rim is instead refused by
    /// region growing's distance criterion d0, and the smoothing across it is part of why the
    /// contour lies inside the outline.
    fn default() -> Self {
        Self {
            search: NeighbourSearch::Window { half_width: 2 },
            min_neighbours: 6,
            viewpoint_mm: [0.0; 3],
        }
    }
}

/// Per-pixel unit normals and curvatures of an organized cloud; `NaN` where there is none.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceNormals {
    pub width: usize,
    pub height: usize,
    /// Row-major unit normals pointing towards the viewpoint.
    pub normals: Vec<[f64; 3]>,
    /// Row-major curvature `λ₀ / (λ₀ + λ₁ + λ₂)`.
    pub curvature: Vec<f64>,
}

impl SurfaceNormals {
    /// True when pixel `i` has a normal.
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        self.curvature[i].is_finite()
    }
    /// Number of pixels with a normal.
    pub fn valid_count(&self) -> usize {
        self.curvature.iter().filter(|c| c.is_finite()).count()
    }
}

/// PlanePCA normals and curvature (eq. 8) for every valid point of `cloud`.
pub fn estimate_normals(cloud: &OrganizedCloud, params: &NormalParams) -> Result<SurfaceNormals> {
    if params.min_neighbours < 3 {
        return Err(VisionError::Parameter {
            name: "min_neighbours",
            reason: format!("{} < 3: a plane needs three points", params.min_neighbours),
        });
    }
    if !params.viewpoint_mm.iter().all(|v| v.is_finite()) {
        return Err(VisionError::Parameter {
            name: "viewpoint_mm",
            reason: "must be finite".into(),
        });
    }
    match params.search {
        NeighbourSearch::Window { half_width } => {
            if half_width == 0 || half_width > 32 {
                return Err(VisionError::Parameter {
                    name: "half_width",
                    reason: format!("{half_width} must be in 1..=32"),
                });
            }
            Ok(window_normals(cloud, half_width, params))
        }
        NeighbourSearch::WindowKnn { half_width, k } => {
            let side = 2 * half_width + 1;
            if half_width == 0 || half_width > 8 || k < params.min_neighbours || k > side * side {
                return Err(VisionError::Parameter {
                    name: "window_knn",
                    reason: format!(
                        "half_width {half_width} must be in 1..=8 and k {k} in min_neighbours..=(2h+1)²"
                    ),
                });
            }
            Ok(window_knn_normals(cloud, half_width, k, params))
        }
        NeighbourSearch::KdTree { k } => {
            if k < params.min_neighbours || k > 1024 {
                return Err(VisionError::Parameter {
                    name: "k",
                    reason: format!("{k} must be in min_neighbours..=1024"),
                });
            }
            kdtree_normals(cloud, k, params)
        }
    }
}

/// Normal, curvature from the upper triangle of a covariance; flipped towards `view - p`.
#[inline]
fn plane_from_cov(cov: [f64; 6], to_view: [f64; 3]) -> Option<([f64; 3], f64)> {
    let trace = cov[0] + cov[3] + cov[5];
    if !(trace > 0.0) {
        return None;
    }
    plane_from_eigenpair(smallest_eigenpair_upper(cov), trace, to_view)
}

/// Normal and curvature from the smallest eigenpair of a covariance of the given trace.
#[inline]
fn plane_from_eigenpair(
    pair: Option<(f64, nalgebra::Vector3<f64>)>,
    trace: f64,
    to_view: [f64; 3],
) -> Option<([f64; 3], f64)> {
    if !(trace > 0.0) {
        return None;
    }
    let (lam0, mut n) = pair?;
    let lam0 = lam0.max(0.0);
    if n.x * to_view[0] + n.y * to_view[1] + n.z * to_view[2] < 0.0 {
        n = -n;
    }
    Some(([n.x, n.y, n.z], lam0 / trace))
}

const CH: usize = 10;

fn window_normals(cloud: &OrganizedCloud, h: usize, params: &NormalParams) -> SurfaceNormals {
    let (w, ht) = (cloud.width(), cloud.height());
    let pts = cloud.points();
    // Offset coordinates by a reference point so the moment sums stay well conditioned.
    let mut reference = [0.0f64; 3];
    let mut n_valid = 0.0;
    for p in pts.iter().filter(|p| p[2].is_finite()) {
        for a in 0..3 {
            reference[a] += p[a];
        }
        n_valid += 1.0;
    }
    if n_valid > 0.0 {
        reference = reference.map(|r| r / n_valid);
    }
    // Moments [1, x, y, z, xx, xy, xz, yy, yz, zz] summed per column over the band of rows
    // v−h..=v+h, updated row by row (add the row entering, subtract the one leaving); the window
    // sum at (u, v) is then the sum of 2h+1 column entries. Memory is one row of sums, and
    // invalid pixels cost nothing.
    let moments = |p: [f64; 3]| {
        let (x, y, z) = (
            p[0] - reference[0],
            p[1] - reference[1],
            p[2] - reference[2],
        );
        [1.0, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z]
    };
    let mut band = vec![[0.0f64; CH]; w];
    let update = |row: usize, sign: f64, band: &mut [[f64; CH]]| {
        for (col, p) in band.iter_mut().zip(&pts[row * w..(row + 1) * w]) {
            if p[2].is_finite() {
                let m = moments(*p);
                for c in 0..CH {
                    col[c] += sign * m[c];
                }
            }
        }
    };
    for row in 0..h.min(ht) {
        update(row, 1.0, &mut band);
    }
    let mut normals = vec![[f64::NAN; 3]; w * ht];
    let mut curvature = vec![f64::NAN; w * ht];
    let min_n = params.min_neighbours as f64;
    let vp = params.viewpoint_mm;
    let mut row: Vec<(usize, [f64; 6], [f64; 3])> = Vec::with_capacity(w);
    for v in 0..ht {
        if v + h < ht {
            update(v + h, 1.0, &mut band);
        }
        if v > h {
            update(v - h - 1, -1.0, &mut band);
        }
        for u in 0..w {
            let i = v * w + u;
            let p = pts[i];
            if !p[2].is_finite() {
                continue;
            }
            let u0 = u.saturating_sub(h);
            let u1 = (u + h + 1).min(w);
            let mut s = [0.0f64; CH];
            for col in &band[u0..u1] {
                for ch in 0..CH {
                    s[ch] += col[ch];
                }
            }
            let n = s[0];
            if n < min_n {
                continue;
            }
            let (mx, my, mz) = (s[1] / n, s[2] / n, s[3] / n);
            let cov = [
                s[4] - s[1] * mx,
                s[5] - s[1] * my,
                s[6] - s[1] * mz,
                s[7] - s[2] * my,
                s[8] - s[2] * mz,
                s[9] - s[3] * mz,
            ];
            row.push((i, cov, [vp[0] - p[0], vp[1] - p[1], vp[2] - p[2]]));
        }
        // The row's eigen-solves two at a time (see `smallest_eigenpairs_upper_x2`).
        let mut put = |(i, cov, to_view): (usize, [f64; 6], [f64; 3]), pair| {
            let trace = cov[0] + cov[3] + cov[5];
            if let Some((nrm, curv)) = plane_from_eigenpair(pair, trace, to_view) {
                normals[i] = nrm;
                curvature[i] = curv;
            }
        };
        let mut pairs = row.chunks_exact(2);
        for two in &mut pairs {
            let [a, b] = smallest_eigenpairs_upper_x2([two[0].1, two[1].1]);
            put(two[0], a);
            put(two[1], b);
        }
        for &one in pairs.remainder() {
            put(one, smallest_eigenpair_upper(one.1));
        }
        row.clear();
    }
    SurfaceNormals {
        width: w,
        height: ht,
        normals,
        curvature,
    }
}

fn window_knn_normals(
    cloud: &OrganizedCloud,
    h: usize,
    k: usize,
    params: &NormalParams,
) -> SurfaceNormals {
    let (w, ht) = (cloud.width(), cloud.height());
    let pts = cloud.points();
    let mut normals = vec![[f64::NAN; 3]; w * ht];
    let mut curvature = vec![f64::NAN; w * ht];
    let side = 2 * h + 1;
    let mut cand: Vec<(f64, [f64; 3])> = Vec::with_capacity(side * side);
    let vp = params.viewpoint_mm;
    for v in 0..ht {
        let (v0, v1) = (v.saturating_sub(h), (v + h + 1).min(ht));
        for u in 0..w {
            let i = v * w + u;
            let p = pts[i];
            if !p[2].is_finite() {
                continue;
            }
            let (u0, u1) = (u.saturating_sub(h), (u + h + 1).min(w));
            cand.clear();
            for vv in v0..v1 {
                for q in &pts[vv * w + u0..vv * w + u1] {
                    if q[2].is_finite() {
                        // Relative to the query point: small numbers, no cancellation.
                        let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
                        cand.push((d[0] * d[0] + d[1] * d[1] + d[2] * d[2], d));
                    }
                }
            }
            if cand.len() < params.min_neighbours {
                continue;
            }
            let m = k.min(cand.len());
            if m < cand.len() {
                cand.select_nth_unstable_by(m - 1, |a, b| a.0.total_cmp(&b.0));
            }
            let mut s = [0.0f64; 9];
            for (_, d) in &cand[..m] {
                s[0] += d[0];
                s[1] += d[1];
                s[2] += d[2];
                s[3] += d[0] * d[0];
                s[4] += d[0] * d[1];
                s[5] += d[0] * d[2];
                s[6] += d[1] * d[1];
                s[7] += d[1] * d[2];
                s[8] += d[2] * d[2];
            }
            let n = m as f64;
            let (mx, my, mz) = (s[0] / n, s[1] / n, s[2] / n);
            let cov = [
                s[3] - s[0] * mx,
                s[4] - s[0] * my,
                s[5] - s[0] * mz,
                s[6] - s[1] * my,
                s[7] - s[1] * mz,
                s[8] - s[2] * mz,
            ];
            if let Some((nrm, curv)) =
                plane_from_cov(cov, [vp[0] - p[0], vp[1] - p[1], vp[2] - p[2]])
            {
                normals[i] = nrm;
                curvature[i] = curv;
            }
        }
    }
    SurfaceNormals {
        width: w,
        height: ht,
        normals,
        curvature,
    }
}

fn kdtree_normals(
    cloud: &OrganizedCloud,
    k: usize,
    params: &NormalParams,
) -> Result<SurfaceNormals> {
    let (pts, idx) = cloud.valid_points();
    if pts.len() < k {
        return Err(VisionError::Parameter {
            name: "k",
            reason: format!(
                "{k} neighbours requested but the cloud has {} valid points",
                pts.len()
            ),
        });
    }
    let results = normals_of_points(&pts, k, params.viewpoint_mm)?;
    let n = cloud.width() * cloud.height();
    let mut normals = vec![[f64::NAN; 3]; n];
    let mut curvature = vec![f64::NAN; n];
    for (r, &i) in results.into_iter().zip(&idx) {
        if let Some((nrm, c)) = r {
            normals[i] = nrm;
            curvature[i] = c;
        }
    }
    Ok(SurfaceNormals {
        width: cloud.width(),
        height: cloud.height(),
        normals,
        curvature,
    })
}

/// Per point: unit normal towards the viewpoint and curvature, `None` where undefined.
pub type PointNormals = Vec<Option<([f64; 3], f64)>>;

/// PlanePCA (eq. 8) on an unorganized point list with the exact `k` nearest neighbours (query
/// point included) from a kd-tree: per point `Some((unit normal towards viewpoint, curvature))`,
/// `None` for degenerate neighbourhoods (all points coincide) or non-finite points.
pub fn normals_of_points(
    points: &[[f64; 3]],
    k: usize,
    viewpoint_mm: [f64; 3],
) -> Result<PointNormals> {
    if k < 3 || k > points.len() {
        return Err(VisionError::Parameter {
            name: "k",
            reason: format!(
                "{k} must be at least 3 and at most the {} points",
                points.len()
            ),
        });
    }
    if points.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(VisionError::Parameter {
            name: "points",
            reason: "all points of an unorganized cloud must be finite".into(),
        });
    }
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(points).map_err(|e| VisionError::Parameter {
            name: "points",
            reason: format!("kd-tree construction failed: {e:?}"),
        })?;
    let kk = NonZero::new(k).expect("k >= 3");
    Ok(points
        .par_iter()
        .map(|q| {
            let nn = tree
                .query(q)
                .nearest_n::<SquaredEuclidean<f64>>(kk)
                .execute();
            let mut mean = [0.0f64; 3];
            for r in &nn {
                let p = points[r.item as usize];
                for a in 0..3 {
                    mean[a] += p[a];
                }
            }
            let m = nn.len() as f64;
            mean = mean.map(|s| s / m);
            let mut cov = [0.0f64; 6];
            for r in &nn {
                let p = points[r.item as usize];
                let (x, y, z) = (p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]);
                cov[0] += x * x;
                cov[1] += x * y;
                cov[2] += x * z;
                cov[3] += y * y;
                cov[4] += y * z;
                cov[5] += z * z;
            }
            plane_from_cov(
                cov,
                [
                    viewpoint_mm[0] - q[0],
                    viewpoint_mm[1] - q[1],
                    viewpoint_mm[2] - q[2],
                ],
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::cloud::DepthImage;

    /// Depth image of the plane through (0,0,z0) with normal n, seen by `k`.
    fn plane_depth(k: &Intrinsics, n: [f64; 3], z0: f64) -> DepthImage {
        let mut d = Vec::new();
        for v in 0..k.height {
            for u in 0..k.width {
                let ray = [(u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0];
                // n · (t ray − (0,0,z0)) = 0
                let t = n[2] * z0 / (n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2]);
                d.push(t as f32);
            }
        }
        DepthImage::from_f32_mm(k.width, k.height, d).unwrap()
    }

    fn small() -> Intrinsics {
        Intrinsics {
            width: 40,
            height: 30,
            fx: 40.0,
            fy: 40.0,
            cx: 19.5,
            cy: 14.5,
        }
    }

    #[test]
    fn tilted_plane_normals_point_to_camera_with_zero_curvature() {
        let k = small();
        let n_true = nalgebra::Vector3::new(0.0, -0.5, -1.0).normalize();
        let depth = plane_depth(&k, n_true.into(), 1000.0);
        let cloud = OrganizedCloud::from_depth(&depth, &k).unwrap();
        for search in [
            NeighbourSearch::Window { half_width: 2 },
            NeighbourSearch::KdTree { k: 12 },
        ] {
            let params = NormalParams {
                search,
                ..Default::default()
            };
            let s = estimate_normals(&cloud, &params).unwrap();
            assert_eq!(s.valid_count(), 40 * 30);
            for i in 0..s.normals.len() {
                let n = nalgebra::Vector3::from(s.normals[i]);
                // Depth is stored as f32, so allow its rounding.
                assert!(n.dot(&n_true) > 0.9999, "{search:?} pixel {i}: {n}");
                assert!(
                    s.curvature[i] < 1e-5,
                    "{search:?} curvature {}",
                    s.curvature[i]
                );
            }
        }
    }

    #[test]
    fn step_edge_has_high_curvature_and_invalid_pixels_have_none() {
        let k = small();
        let mut d = vec![1000.0f32; 40 * 30];
        for v in 0..30 {
            for u in 20..40 {
                d[v * 40 + u] = 1300.0;
            }
        }
        d[5 * 40 + 5] = 0.0;
        let depth = DepthImage::from_f32_mm(40, 30, d).unwrap();
        let cloud = OrganizedCloud::from_depth(&depth, &k).unwrap();
        let window = NormalParams {
            search: NeighbourSearch::Window { half_width: 2 },
            ..Default::default()
        };
        let s = estimate_normals(&cloud, &window).unwrap();
        // Windows straddling the step either look curved or, PCA fitting a ramp through the two
        // levels, have a normal tilted far from the flat parts' — both stop region growing.
        for u in 18..=21 {
            let i = 15 * 40 + u;
            let tilt = s.normals[i][2].abs().acos().to_degrees();
            assert!(
                s.curvature[i] > 0.1 || tilt > 8.0,
                "u = {u}: curvature {} tilt {tilt}",
                s.curvature[i]
            );
        }
        // The organized 16 nearest neighbours stay on their own level wherever the window holds
        // 16 points of it (two columns from the step): flat there.
        let wknn = NormalParams {
            search: NeighbourSearch::WindowKnn {
                half_width: 2,
                k: 16,
            },
            ..Default::default()
        };
        let knn = estimate_normals(&cloud, &wknn).unwrap();
        for u in [18, 21] {
            let i = 15 * 40 + u;
            assert!(
                knn.normals[i][2].abs() > 0.999 && knn.curvature[i] < 1e-3,
                "u = {u}"
            );
        }
        assert!(s.curvature[15 * 40 + 10] < 1e-6);
        assert!(!s.is_valid(5 * 40 + 5));
    }

    #[test]
    fn bad_parameters_are_refused() {
        let k = small();
        let cloud =
            OrganizedCloud::from_depth(&plane_depth(&k, [0.0, 0.0, -1.0], 900.0), &k).unwrap();
        let mut p = NormalParams {
            min_neighbours: 2,
            ..Default::default()
        };
        assert!(estimate_normals(&cloud, &p).is_err());
        p.min_neighbours = 6;
        p.search = NeighbourSearch::Window { half_width: 0 };
        assert!(estimate_normals(&cloud, &p).is_err());
        p.search = NeighbourSearch::KdTree { k: 5 };
        assert!(estimate_normals(&cloud, &p).is_err());
        assert!(normals_of_points(&[[0.0; 3]; 2], 3, [0.0; 3]).is_err());
    }
}
