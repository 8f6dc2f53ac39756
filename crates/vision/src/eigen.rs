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
/// triangle `[a00, a01, a02, a11, a12, a22]`: the trigonometric eigenvalue and one cross product
/// of the rows of `A − λ₀I`, about three times cheaper than [`sym_eigen3_upper`], to which it
/// falls back when λ₀ is (nearly) repeated and the cross product is ill-conditioned. Constant work;
/// `None` for non-finite input.
pub fn smallest_eigenpair_upper(u: [f64; 6]) -> Option<(f64, Vector3<f64>)> {
    if !u.iter().all(|v| v.is_finite()) {
        return None;
    }
    let scale = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale == 0.0 {
        return Some((0.0, Vector3::z()));
    }
    let [b00, b01, b02, b11, b12, b22] = u.map(|v| v / scale);
    let q = (b00 + b11 + b22) / 3.0;
    let (c00, c11, c22) = (b00 - q, b11 - q, b22 - q);
    let p2 = (c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * (b01 * b01 + b02 * b02 + b12 * b12)) / 6.0;
    if p2 > 1e-30 {
        let p = p2.sqrt();
        let (d00, d11, d22, d01, d02, d12) = (c00 / p, c11 / p, c22 / p, b01 / p, b02 / p, b12 / p);
        let det = d00 * (d11 * d22 - d12 * d12) - d01 * (d01 * d22 - d12 * d02)
            + d02 * (d01 * d12 - d11 * d02);
        let phi = (0.5 * det).clamp(-1.0, 1.0).acos() / 3.0;
        let lam = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        let lam_mid = q + 2.0 * p * (phi - 2.0 * std::f64::consts::FRAC_PI_3).cos();
        // Well separated from the middle eigenvalue: the rows of B − λI span a plane.
        if lam_mid - lam > 1e-6 * p {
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
                return Some((lam * scale, best / nb.sqrt()));
            }
        }
    }
    let e = sym_eigen3_upper(u)?;
    Some((e.values[0], e.vectors[0]))
}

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
