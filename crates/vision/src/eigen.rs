//! A closed-form, always-terminating eigen-decomposition of symmetric 3 × 3 matrices.
//!
//! PlanePCA (exploration paper eq. 8) needs the eigenpairs of one covariance matrix per pixel.
//! Iterative solvers (e.g. nalgebra's `symmetric_eigen`) iterate until convergence and can spin on
//! degenerate or non-finite input; this solver does a fixed amount of work:
//!
//! 1. scale the matrix by its largest entry (no overflow/underflow), shift by the mean eigenvalue;
//! 2. eigenvalues from the trigonometric solution of the characteristic cubic;
//! 3. the eigenvector of the best-separated eigenvalue as the largest cross product of two rows of
//!    `A − λI`;
//! 4. the other two from an exact 2 × 2 symmetric problem (one Jacobi rotation) in the plane
//!    orthogonal to it, so the three vectors are orthonormal to rounding even for repeated
//!    eigenvalues.

use nalgebra::{Matrix3, Vector3};

/// Eigenvalues in ascending order with their unit eigenvectors (`vectors[j]` belongs to
/// `values[j]`); the vectors are orthonormal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymEigen3 {
    pub values: [f64; 3],
    pub vectors: [Vector3<f64>; 3],
}

impl SymEigen3 {
    /// `V Λ Vᵀ`, the matrix this decomposition represents.
    pub fn reconstruct(&self) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for j in 0..3 {
            m += self.values[j] * self.vectors[j] * self.vectors[j].transpose();
        }
        m
    }
}

/// Eigen-decomposition of the symmetric matrix `a` (only its upper triangle is read).
/// Returns `None` if any entry read is not finite. Constant work, no iteration.
pub fn sym_eigen3(a: &Matrix3<f64>) -> Option<SymEigen3> {
    sym_eigen3_upper([
        a[(0, 0)],
        a[(0, 1)],
        a[(0, 2)],
        a[(1, 1)],
        a[(1, 2)],
        a[(2, 2)],
    ])
}

/// As [`sym_eigen3`], from the upper triangle `[a00, a01, a02, a11, a12, a22]`.
pub fn sym_eigen3_upper(u: [f64; 6]) -> Option<SymEigen3> {
    if !u.iter().all(|v| v.is_finite()) {
        return None;
    }
    let scale = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale == 0.0 {
        return Some(identity_with(0.0));
    }
    let [b00, b01, b02, b11, b12, b22] = u.map(|v| v / scale);
    let q = (b00 + b11 + b22) / 3.0;
    let (c00, c11, c22) = (b00 - q, b11 - q, b22 - q);
    let off = b01 * b01 + b02 * b02 + b12 * b12;
    let p2 = (c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * off) / 6.0;
    if p2 <= 1e-30 {
        // A multiple of the identity (to rounding).
        return Some(identity_with(q * scale));
    }
    let p = p2.sqrt();
    let (d00, d11, d22, d01, d02, d12) = (c00 / p, c11 / p, c22 / p, b01 / p, b02 / p, b12 / p);
    let det = d00 * (d11 * d22 - d12 * d12) - d01 * (d01 * d22 - d12 * d02)
        + d02 * (d01 * d12 - d11 * d02);
    let r = (0.5 * det).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l_max = q + 2.0 * p * phi.cos();
    let l_min = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l_mid = 3.0 * q - l_max - l_min;
    let isolated = if l_max - l_mid >= l_mid - l_min {
        l_max
    } else {
        l_min
    };

    let m = Matrix3::new(b00, b01, b02, b01, b11, b12, b02, b12, b22);
    let v0 = null_vector(&m, isolated);
    let (u1, w1) = orthonormal_complement(&v0);
    // 2×2 symmetric problem in span{u1, w1}.
    let mu = m * u1;
    let mw = m * w1;
    let (a, b, c) = (u1.dot(&mu), u1.dot(&mw), w1.dot(&mw));
    let (cs, sn) = if b == 0.0 {
        (1.0, 0.0)
    } else {
        let theta = 0.5 * (2.0 * b).atan2(a - c);
        (theta.cos(), theta.sin())
    };
    let v1 = (cs * u1 + sn * w1).normalize();
    let v2 = v0.cross(&v1).normalize();
    let lam0 = v0.dot(&(m * v0));
    let lam1 = v1.dot(&(m * v1));
    let lam2 = v2.dot(&(m * v2));
    let mut pairs = [(lam0, v0), (lam1, v1), (lam2, v2)];
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    Some(SymEigen3 {
        values: pairs.map(|(l, _)| l * scale),
        vectors: pairs.map(|(_, v)| v),
    })
}

/// The smallest eigenvalue and its unit eigenvector only — what PlanePCA needs — from the upper
/// triangle `[a00, a01, a02, a11, a12, a22]`, without trigonometry: λ₀ is the smallest root of
/// the characteristic polynomial `p(λ) = λ³ − c₂λ² + c₁λ − c₀`, found by at most
/// [`ROOT_ITERATIONS`] Halley steps from λ = 0 (for a covariance, 0 ≤ λ₀ and `p` is concave
/// and increasing below λ₀, so the iterates rise onto λ₀, cubically once close; a plane's
/// λ₀ ≪ λ₁ takes 2–3 steps), checked to be the smallest root (below the mean
/// eigenvalue, at least 1 % of the trace below λ₁ of the deflated quadratic), and the vector
/// from one cross product of the rows of `A − λ₀I`. Falls back to the trigonometric
/// [`sym_eigen3_upper`] whenever a check fails (indefinite input, repeated or nearly repeated λ₀,
/// no convergence). Bounded work; `None` for non-finite input.
pub fn smallest_eigenpair_upper(u: [f64; 6]) -> Option<(f64, Vector3<f64>)> {
    let s = match Scaled::new(u) {
        Ok(s) => s,
        Err(answer) => return answer,
    };
    let (mut lam, mut valid, mut step) = (0.0f64, true, 0.0);
    for _ in 0..BRANCH_FREE_STEPS {
        let (st, ok) = s.halley(lam);
        valid &= ok;
        step = st;
        lam -= st;
    }
    s.finish(lam, step, valid)
}

/// [`smallest_eigenpair_upper`] of two matrices at once, with the same result for each: the
/// first Halley steps of both run in lock-step, so their (latency-bound) dependency chains
/// overlap in the processor — about half the time per matrix for the per-pixel solves of
/// [`crate::normals`].
pub fn smallest_eigenpairs_upper_x2(u: [[f64; 6]; 2]) -> [Option<(f64, Vector3<f64>)>; 2] {
    let (a, b) = match (Scaled::new(u[0]), Scaled::new(u[1])) {
        (Ok(a), Ok(b)) => (a, b),
        _ => {
            return [
                smallest_eigenpair_upper(u[0]),
                smallest_eigenpair_upper(u[1]),
            ]
        }
    };
    let (mut la, mut va, mut sa) = (0.0f64, true, 0.0);
    let (mut lb, mut vb, mut sb) = (0.0f64, true, 0.0);
    for _ in 0..BRANCH_FREE_STEPS {
        let (x, okx) = a.halley(la);
        let (y, oky) = b.halley(lb);
        va &= okx;
        vb &= oky;
        sa = x;
        sb = y;
        la -= x;
        lb -= y;
    }
    [a.finish(la, sa, va), b.finish(lb, sb, vb)]
}

/// A matrix scaled by its largest entry, with the coefficients of its characteristic
/// polynomial `λ³ − c₂λ² + c₁λ − c₀`.
#[derive(Clone, Copy)]
struct Scaled {
    u: [f64; 6],
    scale: f64,
    b: [f64; 6],
    c2: f64,
    c1: f64,
    c0: f64,
}

impl Scaled {
    /// `Err` carries the answer for input that needs no iteration (non-finite or zero).
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn new(u: [f64; 6]) -> Result<Self, Option<(f64, Vector3<f64>)>> {
        if !u.iter().all(|v| v.is_finite()) {
            return Err(None);
        }
        let scale = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 {
            return Err(Some((0.0, Vector3::z())));
        }
        let inv = 1.0 / scale;
        let b = u.map(|v| v * inv);
        let [b00, b01, b02, b11, b12, b22] = b;
        Ok(Self {
            u,
            scale,
            b,
            c2: b00 + b11 + b22,
            c1: b00 * b11 + b00 * b22 + b11 * b22 - b01 * b01 - b02 * b02 - b12 * b12,
            c0: b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
                + b02 * (b01 * b12 - b11 * b02),
        })
    }

    /// One Halley step (cubic convergence) at `lam`, and whether it was well defined there.
    #[inline(always)]
    fn halley(&self, lam: f64) -> (f64, bool) {
        let (c2, c1, c0) = (self.c2, self.c1, self.c0);
        let f = ((lam - c2) * lam + c1) * lam - c0;
        let df = (3.0 * lam - 2.0 * c2) * lam + c1;
        let d2f = 6.0 * lam - 2.0 * c2;
        let denom = 2.0 * df * df - f * d2f;
        (2.0 * f * df / denom, df > 0.0 && denom > 0.0)
    }

    /// The gap λ₁ − λ₀ from the deflated quadratic (the other two roots have sum s and product
    /// c₁ − λ₀s).
    #[inline(always)]
    fn gap(&self, lam: f64) -> f64 {
        let s = self.c2 - lam;
        let prod = self.c1 - lam * s;
        let disc = (0.25 * s * s - prod).max(0.0);
        (0.5 * s - disc.sqrt()) - lam
    }

    /// After the branch-free steps: checked steps until the stopping rule, then the vector, or
    /// the trigonometric solver. Near a double root convergence slows down, so the stopping
    /// rule is relative to the gap: a step δ ≤ 1e-6 (λ₁ − λ₀) leaves an error of order
    /// δ³/(λ₁ − λ₀)², i.e. λ₀ exact to rounding.
    fn finish(&self, mut lam: f64, mut step: f64, valid: bool) -> Option<(f64, Vector3<f64>)> {
        let c2 = self.c2;
        let mut separation = None;
        if valid {
            for k in 0..=(ROOT_ITERATIONS - BRANCH_FREE_STEPS) {
                if k > 0 {
                    let (st, ok) = self.halley(lam);
                    if !ok {
                        break;
                    }
                    step = st;
                    lam -= st;
                }
                if step.abs() <= 1e-4 * c2.abs() {
                    let g = self.gap(lam);
                    if step.abs() <= 1e-6 * g {
                        separation = Some(g);
                        break;
                    }
                }
            }
        }
        // Well separated from the middle eigenvalue (the root is then well conditioned, and the
        // rows of B − λI span a plane); otherwise the trigonometric solver below.
        if separation.is_some_and(|g| lam < c2 / 3.0 && g > 1e-2 * c2.abs()) {
            let [b00, b01, b02, b11, b12, b22] = self.b;
            let r0 = Vector3::new(b00 - lam, b01, b02);
            let r1 = Vector3::new(b01, b11 - lam, b12);
            let r2 = Vector3::new(b02, b12, b22 - lam);
            let (x01, x02, x12) = (r0.cross(&r1), r0.cross(&r2), r1.cross(&r2));
            let (n01, n02, n12) = (x01.norm_squared(), x02.norm_squared(), x12.norm_squared());
            let (best, nb) = if n01 >= n02 && n01 >= n12 {
                (x01, n01)
            } else if n02 >= n12 {
                (x02, n02)
            } else {
                (x12, n12)
            };
            if nb > 1e-20 {
                return Some((lam * self.scale, best / nb.sqrt()));
            }
        }
        let e = sym_eigen3_upper(self.u)?;
        Some((e.values[0], e.vectors[0]))
    }
}

/// Most Halley steps [`smallest_eigenpair_upper`] takes before falling back to the
/// trigonometric solver.
pub const ROOT_ITERATIONS: usize = 12;

/// Halley steps taken before the first convergence check.
const BRANCH_FREE_STEPS: usize = 3;

fn identity_with(value: f64) -> SymEigen3 {
    SymEigen3 {
        values: [value; 3],
        vectors: [Vector3::x(), Vector3::y(), Vector3::z()],
    }
}

/// Unit vector spanning (approximately) the null space of `m − λI`, assuming λ is a simple
/// eigenvalue; degenerate cases fall back to a vector orthogonal to the dominant row.
fn null_vector(m: &Matrix3<f64>, lambda: f64) -> Vector3<f64> {
    let s = m - Matrix3::identity() * lambda;
    let r0 = s.row(0).transpose();
    let r1 = s.row(1).transpose();
    let r2 = s.row(2).transpose();
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let (best, norm2) =
        candidates
            .iter()
            .map(|c| (c, c.norm_squared()))
            .fold(
                (&candidates[0], -1.0),
                |acc, x| if x.1 > acc.1 { x } else { acc },
            );
    let row_scale = r0
        .norm_squared()
        .max(r1.norm_squared())
        .max(r2.norm_squared());
    if norm2 > 1e-28 * row_scale * row_scale && norm2 > 0.0 {
        return best / norm2.sqrt();
    }
    // Rank ≤ 1: any vector orthogonal to the dominant row is in the null space.
    let rows = [r0, r1, r2];
    let dominant = rows.iter().fold(&rows[0], |acc, r| {
        if r.norm_squared() > acc.norm_squared() {
            r
        } else {
            acc
        }
    });
    if dominant.norm_squared() == 0.0 {
        return Vector3::x();
    }
    orthonormal_complement(&dominant.normalize()).0
}

/// Two unit vectors completing the unit vector `v` to an orthonormal basis.
fn orthonormal_complement(v: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let u = if v.x.abs() > v.y.abs() {
        Vector3::new(-v.z, 0.0, v.x) / (v.x * v.x + v.z * v.z).sqrt()
    } else {
        Vector3::new(0.0, v.z, -v.y) / (v.y * v.y + v.z * v.z).sqrt()
    };
    let w = v.cross(&u).normalize();
    (u, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use proptest::prelude::*;

    fn check(a: &Matrix3<f64>, tol_rel: f64) {
        let e = sym_eigen3(a).expect("finite input");
        let scale = a.abs().max().max(1e-300);
        let err = (e.reconstruct() - a).abs().max() / scale;
        assert!(err <= tol_rel, "reconstruction error {err:e} for {a}");
        for i in 0..3 {
            assert!((e.vectors[i].norm() - 1.0).abs() < 1e-9);
            for j in 0..i {
                assert!(
                    e.vectors[i].dot(&e.vectors[j]).abs() < 1e-9,
                    "not orthogonal"
                );
            }
        }
        assert!(e.values[0] <= e.values[1] && e.values[1] <= e.values[2]);
    }

    #[test]
    fn degenerate_matrices_terminate_and_decompose() {
        check(&Matrix3::zeros(), 0.0);
        check(&(Matrix3::identity() * 7.0), 1e-12);
        let v = Vector3::new(1.0, 2.0, -3.0);
        check(&(v * v.transpose()), 1e-10); // rank 1, double eigenvalue 0
        let w = Vector3::new(0.5, -1.0, 0.25);
        check(&(v * v.transpose() + w * w.transpose()), 1e-10); // rank 2
        check(&(Matrix3::identity() * 1e150), 1e-12);
        check(&(v * v.transpose() * 1e-150), 1e-10);
        check(
            &Matrix3::from_diagonal(&Vector3::new(1e10, 1e-10, 1.0)),
            1e-12,
        );
        check(
            &Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, 2.0 + 1e-13)),
            1e-12,
        );
        assert!(sym_eigen3(&Matrix3::from_element(f64::NAN)).is_none());
        let mut inf = Matrix3::identity();
        inf[(0, 1)] = f64::INFINITY;
        assert!(sym_eigen3(&inf).is_none());
    }

    #[test]
    fn smallest_eigenvector_of_a_plane_covariance_is_its_normal() {
        // Points on the plane z = 0.3 x spread in x and y: normal ∝ (-0.3, 0, 1).
        let mut c = Matrix3::zeros();
        let mut mean = Vector3::zeros();
        let pts: Vec<Vector3<f64>> = (0..25)
            .map(|i| {
                let (x, y) = ((i % 5) as f64, (i / 5) as f64);
                Vector3::new(x, y, 0.3 * x)
            })
            .collect();
        for p in &pts {
            mean += p / 25.0;
        }
        for p in &pts {
            c += (p - mean) * (p - mean).transpose();
        }
        let e = sym_eigen3(&c).unwrap();
        let n = Vector3::new(-0.3, 0.0, 1.0).normalize();
        assert!(e.vectors[0].dot(&n).abs() > 1.0 - 1e-12);
        assert!(e.values[0].abs() < 1e-10);
    }

    proptest! {
        #[test]
        fn smallest_pair_agrees_with_the_full_solver(
            d in prop::array::uniform6(-1e3f64..1e3),
        ) {
            let full = sym_eigen3_upper(d).unwrap();
            let (lam, v) = smallest_eigenpair_upper(d).unwrap();
            let scale = d.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
            prop_assert!((lam - full.values[0]).abs() <= 1e-9 * scale);
            // v is an eigenvector of the smallest eigenvalue: ‖A v − λ v‖ small.
            let a = Matrix3::new(d[0], d[1], d[2], d[1], d[3], d[4], d[2], d[4], d[5]);
            prop_assert!((a * v - v * lam).norm() <= 1e-7 * scale);
            prop_assert!((v.norm() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn smallest_pair_of_plane_like_covariances_matches_the_full_solver(
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in -3.2f64..3.2,
            l1 in 1e-2f64..1e3,
            l2 in 1e-2f64..1e3,
            flat in 0.0f64..1.0,
        ) {
            prop_assume!(Vector3::from(axis).norm() > 1e-3);
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), angle);
            let l0 = flat * flat * flat * l1.min(l2);
            let a = r.matrix() * Matrix3::from_diagonal(&Vector3::new(l0, l1, l2)) * r.matrix().transpose();
            let d = [a[(0, 0)], a[(0, 1)], a[(0, 2)], a[(1, 1)], a[(1, 2)], a[(2, 2)]];
            let (lam, v) = smallest_eigenpair_upper(d).unwrap();
            let scale = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            prop_assert!((lam - l0).abs() <= 1e-12 * scale, "λ0 {lam} vs {l0}");
            let want = r.matrix() * Vector3::x();
            if l1.min(l2) - l0 > 1e-3 * scale {
                prop_assert!(v.dot(&want).abs() > 1.0 - 1e-9, "{v} vs {want}");
            }
        }

        #[test]
        fn the_two_at_once_solver_gives_the_single_results(
            d in prop::array::uniform6(-1e3f64..1e3),
            e in prop::array::uniform6(-1e3f64..1e3),
            psd in any::<bool>(),
        ) {
            // Also covariance-like input (A Aᵀ), the case the fast path serves.
            let m = |d: [f64; 6]| {
                let a = Matrix3::new(d[0], d[1], d[2], d[1], d[3], d[4], d[2], d[4], d[5]);
                let a = if psd { a * a.transpose() } else { a };
                [a[(0, 0)], a[(0, 1)], a[(0, 2)], a[(1, 1)], a[(1, 2)], a[(2, 2)]]
            };
            let (x, y) = (m(d), m(e));
            let both = smallest_eigenpairs_upper_x2([x, y]);
            prop_assert_eq!(both[0], smallest_eigenpair_upper(x));
            prop_assert_eq!(both[1], smallest_eigenpair_upper(y));
            let nan = [f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0];
            prop_assert_eq!(smallest_eigenpairs_upper_x2([nan, x]), [None, smallest_eigenpair_upper(x)]);
        }

        #[test]
        fn random_symmetric_matrices_reconstruct(
            d in prop::array::uniform6(-1e3f64..1e3),
            exp in -20i32..20,
        ) {
            let s = 10f64.powi(exp);
            let a = Matrix3::new(d[0], d[1], d[2], d[1], d[3], d[4], d[2], d[4], d[5]) * s;
            check(&a, 1e-10);
        }

        #[test]
        fn chosen_spectra_including_repeated_eigenvalues(
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in -3.2f64..3.2,
            l in prop::array::uniform3(0usize..4),
            values in prop::array::uniform4(-100.0f64..100.0),
        ) {
            prop_assume!(Vector3::from(axis).norm() > 1e-3);
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), angle);
            // Picking the three eigenvalues from four candidates makes repeats common.
            let lam = Vector3::new(values[l[0]], values[l[1]], values[l[2]]);
            let a = r.matrix() * Matrix3::from_diagonal(&lam) * r.matrix().transpose();
            let a = (a + a.transpose()) * 0.5;
            check(&a, 1e-9);
            let e = sym_eigen3(&a).unwrap();
            let mut sorted = [lam.x, lam.y, lam.z];
            sorted.sort_by(f64::total_cmp);
            for (got, want) in e.values.iter().zip(sorted) {
                prop_assert!((got - want).abs() <= 1e-9 * 100.0);
            }
        }
    }
}
