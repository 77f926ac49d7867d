//! Rotations as Rodrigues vectors (the so(3) exponential and logarithm) with Jacobians.
//!
//! A rotation vector `r = θ·a` (unit axis `a`, angle `θ` in radians) is OpenCV's `rvec`
//! (`cv::Rodrigues`). [`exp`] maps it to a rotation matrix, [`log`] back (θ in `[0, π]`).
//! [`left_jacobian`] is the so(3) left Jacobian `J_l(r)`: for a small `δ`,
//! `exp(r + δ) ≈ exp(J_l(r)·δ)·exp(r)`, hence `∂(exp(r)·p)/∂r = −[exp(r)·p]_× · J_l(r)`, which
//! [`rotate_with_jacobian`] returns.

use nalgebra::{Matrix3, Vector3};

/// Below this angle (radians) the closed forms switch to their Taylor series.
const SMALL_ANGLE: f64 = 1e-6;

/// The skew-symmetric matrix `[v]_×` with `[v]_× · w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The rotation matrix of a Rodrigues vector (`cv::Rodrigues`, vector → matrix).
pub fn exp(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = r.norm_squared();
    let theta = theta2.sqrt();
    let k = skew(r);
    let (a, b) = if theta < SMALL_ANGLE {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    Matrix3::identity() + k * a + k * k * b
}

/// The Rodrigues vector of a rotation matrix (`cv::Rodrigues`, matrix → vector), angle in `[0, π]`.
///
/// The input should be orthonormal with determinant +1; it is not re-orthonormalised, so pass
/// a matrix from an SVD projection if it comes from noisy data.
pub fn log(m: &Matrix3<f64>) -> Vector3<f64> {
    let cos = ((m.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let theta = cos.acos();
    let w = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    if theta < SMALL_ANGLE {
        // sin θ / θ ≈ 1: w = 2 sin θ · a.
        return w * 0.5;
    }
    if std::f64::consts::PI - theta > 1e-4 {
        return w * (theta / (2.0 * theta.sin()));
    }
    // Near π the antisymmetric part vanishes: take the axis from the symmetric part
    // (m + I)/2 = a·aᵀ (exactly at π), using the column with the largest diagonal.
    let s = (m + Matrix3::identity()) * 0.5;
    let i = (0..3)
        .max_by(|&a, &b| s[(a, a)].total_cmp(&s[(b, b)]))
        .unwrap_or(0);
    let mut axis = Vector3::new(s[(0, i)], s[(1, i)], s[(2, i)]);
    let n = axis.norm();
    if n > 0.0 {
        axis /= n;
    }
    // Resolve the sign with the (small) antisymmetric part when it is informative.
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// The so(3) left Jacobian `J_l(r) = I + (1−cos θ)/θ²·[r]_× + (θ−sin θ)/θ³·[r]_×²`.
pub fn left_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = r.norm_squared();
    let theta = theta2.sqrt();
    let k = skew(r);
    let (a, b) = if theta < SMALL_ANGLE {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    Matrix3::identity() + k * a + k * k * b
}

/// `exp(r)·p` and its Jacobian with respect to `r` (3×3).
pub fn rotate_with_jacobian(r: &Vector3<f64>, p: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let q = exp(r) * p;
    let d = -skew(&q) * left_jacobian(r);
    (q, d)
}

/// Projects a near-rotation 3×3 matrix onto SO(3) (closest in Frobenius norm, via SVD).
///
/// Returns `None` if the SVD fails (non-finite input).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    Some(r)
}

#[cfg(test)]
mod tests {
    //! Tolerances: exp/log round trips are exact up to f64 rounding (1e-12 on unit-scale values);
    //! Jacobians are checked against central differences with step 1e-6, whose truncation error
    //! is O(h²)≈1e-12 and rounding error ≈ 1e-16/1e-6 = 1e-10, hence 1e-7.
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(a, b, c)| Vector3::new(a, b, c))
    }

    #[test]
    fn exp_of_quarter_turn_about_z() {
        let m = exp(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let x = m * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn log_near_pi() {
        let r = Vector3::new(1.0, 2.0, -0.5).normalize() * (std::f64::consts::PI - 1e-7);
        let back = log(&exp(&r));
        assert!((back - r).norm() < 1e-6, "{back} vs {r}");
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(r in vec3()) {
            prop_assume!(r.norm() < 3.0);
            let m = exp(&r);
            prop_assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((log(&m) - r).norm() < 1e-9);
        }

        #[test]
        fn rotate_jacobian_matches_finite_differences(r in vec3(), p in vec3()) {
            let (_, d) = rotate_with_jacobian(&r, &p);
            let h = 1e-6;
            for k in 0..3 {
                let mut rp = r;
                rp[k] += h;
                let mut rm = r;
                rm[k] -= h;
                let fd = (exp(&rp) * p - exp(&rm) * p) / (2.0 * h);
                prop_assert!((fd - d.column(k)).norm() < 1e-7, "column {k}");
            }
        }
    }

    #[test]
    fn nearest_rotation_fixes_noise() {
        let r = exp(&Vector3::new(0.3, -0.2, 0.1));
        let noisy = r + Matrix3::from_element(1e-3);
        let fixed = nearest_rotation(&noisy).unwrap();
        assert!((fixed.transpose() * fixed - Matrix3::identity()).norm() < 1e-12);
        assert!((fixed.determinant() - 1.0).abs() < 1e-12);
        assert!((fixed - r).norm() < 5e-3);
    }
}
