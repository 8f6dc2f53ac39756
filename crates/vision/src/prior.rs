//! The visual estimate at a sensor position and the visual prior of eq. 9 (exploration paper
//! §III-C.3).
//!
//! # Conventions (the tactile side must match these)
//!
//! Everything is in the robot's xy plane (the table plane; z is ignored), mm and degrees.
//! The contour is ordered **counter-clockwise** seen from +z (object on the left when walking along
//! it), see [`crate::contour`].
//!
//! - **Edge angle θ**: the fitted tangent direction is `d = (cos θ, sin θ, 0)`, signed so that `d`
//!   points along the counter-clockwise loop — the object lies to the **left** of `d`. (The paper's
//!   sign rule "`p_center · d > 0`" fixes the ±d ambiguity against a reference vector it does not
//!   define further; we take the reference to be the loop's forward direction at the k points,
//!   `Σ (p_{i+1} − p_{i−1})` over the selected contour indices, which for a convex outline equals
//!   requiring `(c_k − c_object) × d > 0`, and still works on non-convex outlines.)
//!   θ ∈ [0, 360), in the **robot (world) frame**: subtract the sensor's yaw for a sensor-frame
//!   grid. Example: a disk, sensor at its rightmost point → θ = 90°.
//! - **Radial distance r**: the signed distance of the sensor centre from the fitted tangent line,
//!   `r = n_in · (p_sensor − c_k)` with the inward normal `n_in = (−sin θ, cos θ)` (d turned +90°,
//!   pointing into the object) and `c_k` the centroid of the k points:
//!   **r > 0 — sensor on the object, r < 0 — over free space**.
//!
//! These are the conventions of `activetouch-sim`'s edge setups (`EdgeRelative`: distance positive
//! on the object, tangent angle with the object on its left), so a grid location value is
//! `location_origin_mm + radial_mm` there. A grid with the opposite radial sign negates r
//! ([`VisualEstimate::negated_radial`]).
//!
//! # Eq. 9
//!
//! `P(r_l, θ_i | z₀) ∝ exp[−(r_l − r)² / (2σ²κ_r²) − Δ(θ_i, θ)² / (2σ²κ_θ²)]` with κ_r the range of the
//! location axis (paper 20 mm), κ_θ = 360° and Δ the angle difference wrapped to (−180°, 180°];
//! normalised over the grid (the paper's 1/(2πσ²) is replaced by the exact normalisation, which is
//! what a prior over discrete classes needs).

use crate::contour::Contour;
use crate::error::{Result, VisionError};
use serde::{Deserialize, Serialize};

/// Edge angle and radial distance seen by vision at a sensor position (conventions in the module
/// docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VisualEstimate {
    /// Signed distance of the sensor centre from the visual edge, mm; positive on the object.
    pub radial_mm: f64,
    /// Edge (tangent) direction in the robot frame, degrees in [0, 360), object on its left.
    pub angle_deg: f64,
    /// Centroid of the k contour points used, robot xy, mm.
    pub centroid_mm: [f64; 2],
}

impl VisualEstimate {
    /// The same estimate for a tactile grid whose radial axis is positive *outside* the object.
    pub fn negated_radial(self) -> Self {
        Self {
            radial_mm: -self.radial_mm,
            ..self
        }
    }
}

/// A visual contour prepared for queries: robot-frame xy points, counter-clockwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisualContour {
    points_mm: Vec<[f64; 2]>,
}

impl VisualContour {
    /// From robot-frame xy points ordered around the loop (either direction; reoriented to
    /// counter-clockwise). Needs at least 3 finite points.
    pub fn new(mut points_mm: Vec<[f64; 2]>) -> Result<Self> {
        if points_mm
            .iter()
            .any(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(VisionError::Parameter {
                name: "contour",
                reason: "contour points must be finite".into(),
            });
        }
        if points_mm.len() < 3 {
            return Err(VisionError::ContourTooShort {
                got: points_mm.len(),
                need: 3,
            });
        }
        let n = points_mm.len();
        let area: f64 = (0..n)
            .map(|i| {
                let (a, b) = (points_mm[i], points_mm[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        if area < 0.0 {
            points_mm.reverse();
        }
        Ok(Self { points_mm })
    }

    /// From a [`Contour`] (its robot-frame points projected to xy).
    pub fn from_contour(contour: &Contour) -> Result<Self> {
        Self::new(contour.robot_mm.iter().map(|p| [p[0], p[1]]).collect())
    }

    /// The counter-clockwise xy points, mm.
    pub fn points_mm(&self) -> &[[f64; 2]] {
        &self.points_mm
    }

    /// The visual estimate at `sensor_mm` (robot xy) from the `k` nearest contour points
    /// (paper: k = 5) with a total-least-squares tangent fit (the orientation-independent form of
    /// the paper's "linear regression": it also fits edges parallel to the y axis).
    pub fn estimate_at(&self, sensor_mm: [f64; 2], k: usize) -> Result<VisualEstimate> {
        if !(sensor_mm[0].is_finite() && sensor_mm[1].is_finite()) {
            return Err(VisionError::Parameter {
                name: "sensor_mm",
                reason: "sensor position must be finite".into(),
            });
        }
        let n = self.points_mm.len();
        if k < 2 || k > n {
            return Err(VisionError::ContourTooShort {
                got: n,
                need: k.max(2),
            });
        }
        let mut order: Vec<(f64, usize)> = self
            .points_mm
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    (p[0] - sensor_mm[0]).powi(2) + (p[1] - sensor_mm[1]).powi(2),
                    i,
                )
            })
            .collect();
        order.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let chosen: Vec<usize> = order[..k].iter().map(|x| x.1).collect();
        let mut c = [0.0f64; 2];
        for &i in &chosen {
            c[0] += self.points_mm[i][0] / k as f64;
            c[1] += self.points_mm[i][1] / k as f64;
        }
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &i in &chosen {
            let (x, y) = (self.points_mm[i][0] - c[0], self.points_mm[i][1] - c[1]);
            sxx += x * x;
            sxy += x * y;
            syy += y * y;
        }
        // Loop-forward reference direction at the chosen points.
        let mut fwd = [0.0f64; 2];
        for &i in &chosen {
            let (a, b) = (self.points_mm[(i + n - 1) % n], self.points_mm[(i + 1) % n]);
            fwd[0] += b[0] - a[0];
            fwd[1] += b[1] - a[1];
        }
        let mut d = if sxx + syy > 0.0 {
            // Principal axis of the 2×2 scatter.
            let phi = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            [phi.cos(), phi.sin()]
        } else {
            // All k points coincide: the loop direction is the only tangent information.
            let m = fwd[0].hypot(fwd[1]);
            if m == 0.0 {
                return Err(VisionError::ContourTooShort { got: 1, need: 2 });
            }
            [fwd[0] / m, fwd[1] / m]
        };
        if d[0] * fwd[0] + d[1] * fwd[1] < 0.0 {
            d = [-d[0], -d[1]];
        }
        let angle_deg = wrap_deg_360(d[1].atan2(d[0]).to_degrees());
        let n_in = [-d[1], d[0]];
        let radial_mm = n_in[0] * (sensor_mm[0] - c[0]) + n_in[1] * (sensor_mm[1] - c[1]);
        Ok(VisualEstimate {
            radial_mm,
            angle_deg,
            centroid_mm: c,
        })
    }
}

/// Wraps an angle in degrees to [0, 360).
pub fn wrap_deg_360(a: f64) -> f64 {
    let r = a.rem_euclid(360.0);
    // rem_euclid of a tiny negative number rounds to 360.0.
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

/// Wraps an angle in degrees to (−180, 180].
pub fn wrap_deg(a: f64) -> f64 {
    let r = a.rem_euclid(360.0);
    if r > 180.0 {
        r - 360.0
    } else {
        r
    }
}

/// Precision and normalisation of the visual prior (eq. 9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PriorParams {
    /// σ: 0 = vision only (all mass on the nearest class), +∞ = uniform (touch only).
    pub sigma: f64,
    /// κ_r: normalisation of the radial term, mm (paper: the 20 mm location range).
    pub kappa_r_mm: f64,
    /// κ_θ: normalisation of the angular term, degrees (paper: 360°).
    pub kappa_theta_deg: f64,
}

impl PriorParams {
    /// Paper values κ_r = 20 mm, κ_θ = 360° with the given σ.
    pub fn paper(sigma: f64) -> Self {
        Self {
            sigma,
            kappa_r_mm: 20.0,
            kappa_theta_deg: 360.0,
        }
    }
}

/// Eq. 9 weights over a tactile grid: `locations_mm` (radial classes r_l, in the same sign
/// convention as `estimate.radial_mm`) × `angles_deg` (θ_i). Returned row-major by location
/// (`index = l * angles_deg.len() + i`), non-negative, summing to 1.
pub fn visual_prior_weights(
    estimate: &VisualEstimate,
    locations_mm: &[f64],
    angles_deg: &[f64],
    params: &PriorParams,
) -> Result<Vec<f64>> {
    let bad = |name, reason: String| Err(VisionError::Parameter { name, reason });
    if locations_mm.is_empty() || angles_deg.is_empty() {
        return bad("grid", "location and angle axes must be non-empty".into());
    }
    if locations_mm
        .iter()
        .chain(angles_deg)
        .any(|v| !v.is_finite())
    {
        return bad("grid", "axis values must be finite".into());
    }
    if !(estimate.radial_mm.is_finite() && estimate.angle_deg.is_finite()) {
        return bad("estimate", format!("{estimate:?} is not finite"));
    }
    if params.sigma.is_nan() || params.sigma < 0.0 {
        return bad("sigma", format!("{} must be ≥ 0 (or +inf)", params.sigma));
    }
    let positive = |k: f64| k > 0.0 && k.is_finite();
    if !positive(params.kappa_r_mm) || !positive(params.kappa_theta_deg) {
        return bad("kappa", "κ_r and κ_θ must be positive and finite".into());
    }
    let (nl, na) = (locations_mm.len(), angles_deg.len());
    let n = nl * na;
    if params.sigma == f64::INFINITY {
        return Ok(vec![1.0 / n as f64; n]);
    }
    // Normalised squared distance of each class from the estimate (in units of κ).
    let q = |l: usize, i: usize| {
        let dr = (locations_mm[l] - estimate.radial_mm) / params.kappa_r_mm;
        let dt = wrap_deg(angles_deg[i] - estimate.angle_deg) / params.kappa_theta_deg;
        dr * dr + dt * dt
    };
    let mut w = vec![0.0f64; n];
    if params.sigma == 0.0 {
        let best = (0..n)
            .map(|j| q(j / na, j % na))
            .fold(f64::INFINITY, f64::min);
        let tol = 1e-12 * best.max(1e-12);
        for (j, x) in w.iter_mut().enumerate() {
            if q(j / na, j % na) <= best + tol {
                *x = 1.0;
            }
        }
    } else {
        let s2 = 2.0 * params.sigma * params.sigma;
        let logs: Vec<f64> = (0..n).map(|j| -q(j / na, j % na) / s2).collect();
        let max = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for j in 0..n {
            w[j] = (logs[j] - max).exp();
        }
    }
    let total: f64 = w.iter().sum();
    for x in &mut w {
        *x /= total;
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn disk(r: f64, n: usize, clockwise: bool) -> VisualContour {
        let mut pts: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                [r * a.cos() + 10.0, r * a.sin() - 5.0]
            })
            .collect();
        if clockwise {
            pts.reverse();
        }
        VisualContour::new(pts).unwrap()
    }

    #[test]
    fn disk_conventions() {
        for cw in [false, true] {
            let c = disk(50.0, 360, cw);
            // Rightmost point, sensor 3 mm outside: θ = 90°, r = −3.
            let e = c.estimate_at([63.0, -5.0], 5).unwrap();
            assert!((e.angle_deg - 90.0).abs() < 0.5, "{e:?}");
            assert!((e.radial_mm + 3.0).abs() < 0.05, "{e:?}");
            // Top point, sensor 4 mm inside: θ = 180°, r = +4.
            let e = c.estimate_at([10.0, 41.0], 5).unwrap();
            assert!((e.angle_deg - 180.0).abs() < 0.5, "{e:?}");
            assert!((e.radial_mm - 4.0).abs() < 0.05, "{e:?}");
            // Bottom point: θ = 0° (or just below 360°).
            let e = c.estimate_at([10.0, -55.0], 5).unwrap();
            assert!(wrap_deg(e.angle_deg).abs() < 0.5, "{e:?}");
            assert!((0.0..360.0).contains(&e.angle_deg));
        }
        assert!(disk(5.0, 10, false).estimate_at([0.0, 0.0], 11).is_err());
        assert!(VisualContour::new(vec![[0.0, 0.0]; 2]).is_err());
    }

    #[test]
    fn non_convex_outline_keeps_the_loop_direction() {
        // An L-shape, counter-clockwise; on the inner (concave) corner's horizontal edge the
        // tangent points in −x (object on the left, i.e. below).
        let mut pts = Vec::new();
        let mut push_line = |a: [f64; 2], b: [f64; 2]| {
            for t in 0..20 {
                let s = t as f64 / 20.0;
                pts.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
            }
        };
        push_line([0.0, 0.0], [100.0, 0.0]);
        push_line([100.0, 0.0], [100.0, 40.0]);
        push_line([100.0, 40.0], [40.0, 40.0]);
        push_line([40.0, 40.0], [40.0, 100.0]);
        push_line([40.0, 100.0], [0.0, 100.0]);
        push_line([0.0, 100.0], [0.0, 0.0]);
        let c = VisualContour::new(pts).unwrap();
        let e = c.estimate_at([70.0, 42.0], 5).unwrap();
        assert!(wrap_deg(e.angle_deg - 180.0).abs() < 1.0, "{e:?}");
        assert!((e.radial_mm + 2.0).abs() < 1e-6, "{e:?}");
    }

    #[test]
    fn prior_peaks_at_the_estimate_and_limits() {
        let est = VisualEstimate {
            radial_mm: 2.0,
            angle_deg: 175.0,
            centroid_mm: [0.0, 0.0],
        };
        let locs: Vec<f64> = (0..20).map(|l| -9.5 + l as f64).collect();
        let angs: Vec<f64> = (0..18).map(|i| -180.0 + 20.0 * i as f64).collect();
        let w = visual_prior_weights(&est, &locs, &angs, &PriorParams::paper(0.1)).unwrap();
        let (arg, _) = w
            .iter()
            .enumerate()
            .fold((0, 0.0), |a, (j, &x)| if x > a.1 { (j, x) } else { a });
        // r = 2 lies between classes 1.5 and 2.5 (equal distance); angle 175° is nearest to −180°
        // through the wrap.
        let (l, i) = (arg / 18, arg % 18);
        assert!(locs[l] == 1.5 || locs[l] == 2.5);
        assert_eq!(angs[i], -180.0);
        let w0 = visual_prior_weights(&est, &locs, &angs, &PriorParams::paper(0.0)).unwrap();
        assert_eq!(w0.iter().filter(|x| **x > 0.0).count(), 2);
        let wi =
            visual_prior_weights(&est, &locs, &angs, &PriorParams::paper(f64::INFINITY)).unwrap();
        assert!(wi.iter().all(|x| (x - 1.0 / 360.0).abs() < 1e-15));
        assert!(visual_prior_weights(&est, &locs, &angs, &PriorParams::paper(-1.0)).is_err());
        assert!(visual_prior_weights(&est, &[], &angs, &PriorParams::paper(1.0)).is_err());
    }

    proptest! {
        #[test]
        fn prior_is_normalised_and_finite(
            r in -50.0f64..50.0, th in -720.0f64..720.0, sigma in 1e-4f64..1e3,
        ) {
            let est = VisualEstimate { radial_mm: r, angle_deg: th, centroid_mm: [0.0; 2] };
            let locs: Vec<f64> = (0..20).map(|l| -10.0 + l as f64).collect();
            let angs: Vec<f64> = (0..18).map(|i| 20.0 * i as f64).collect();
            let w = visual_prior_weights(&est, &locs, &angs, &PriorParams::paper(sigma)).unwrap();
            prop_assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0));
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn angle_estimate_follows_rotation(rot in -180.0f64..180.0, off in -5.0f64..5.0) {
            // A straight edge through the origin with direction rot, object on its left.
            let d = [rot.to_radians().cos(), rot.to_radians().sin()];
            let nl = [-d[1], d[0]];
            let mut pts = Vec::new();
            for t in -30..=30 { pts.push([t as f64 * d[0], t as f64 * d[1]]); }
            // Close the loop far on the object side.
            for t in (-30..=30).rev() {
                pts.push([t as f64 * d[0] + 200.0 * nl[0], t as f64 * d[1] + 200.0 * nl[1]]);
            }
            let c = VisualContour::new(pts).unwrap();
            let sensor = [off * nl[0], off * nl[1]];
            let e = c.estimate_at(sensor, 5).unwrap();
            prop_assert!(wrap_deg(e.angle_deg - rot).abs() < 1e-6);
            prop_assert!((e.radial_mm - off).abs() < 1e-6);
        }
    }
}
