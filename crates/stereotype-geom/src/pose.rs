//! Rigid transforms named `a_from_b` (STYLE.md §3.7).
//!
//! A [`Pose`] stored in a variable `a_from_b` maps a point expressed in frame `b` to frame `a`:
//! `p_a = a_from_b.transform(p_b) = R·p_b + t`. Composition follows the names:
//! `a_from_c = a_from_b * b_from_c`.

use std::ops::Mul;

use nalgebra::{Matrix3, Matrix3x4, Vector3};

use crate::rotation;

/// A rigid transform `p ↦ R·p + t` (rotation matrix `rotation`, translation `translation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// The rotation matrix `R` (orthonormal, determinant +1).
    pub rotation: Matrix3<f64>,
    /// The translation `t` (millimetres by project convention).
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From a rotation matrix and a translation.
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// From a Rodrigues rotation vector (OpenCV `rvec`) and a translation (`tvec`).
    pub fn from_rvec_t(rvec: &Vector3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation: rotation::exp(rvec),
            translation,
        }
    }

    /// The Rodrigues vector of the rotation.
    pub fn rvec(&self) -> Vector3<f64> {
        rotation::log(&self.rotation)
    }

    /// Maps a point from frame `b` to frame `a`: `R·p + t`.
    pub fn transform(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Rotates a direction (no translation).
    pub fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v
    }

    /// The inverse: `b_from_a` for `self = a_from_b`.
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        Self {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// `self * other`: `a_from_c = a_from_b.compose(&b_from_c)`.
    pub fn compose(&self, other: &Pose) -> Self {
        Self {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The 3×4 matrix `[R | t]`.
    pub fn matrix3x4(&self) -> Matrix3x4<f64> {
        let mut m = Matrix3x4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.set_column(3, &self.translation);
        m
    }
}

impl Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}

impl Mul<&Pose> for &Pose {
    type Output = Pose;
    fn mul(self, rhs: &Pose) -> Pose {
        self.compose(rhs)
    }
}

#[cfg(test)]
mod tests {
    //! Exact algebraic identities: only f64 rounding (1e-12) is tolerated.
    use super::*;

    #[test]
    fn compose_inverse_and_transform_agree() {
        let a_from_b =
            Pose::from_rvec_t(&Vector3::new(0.1, 0.2, -0.3), Vector3::new(1.0, 2.0, 3.0));
        let b_from_c =
            Pose::from_rvec_t(&Vector3::new(-0.4, 0.0, 0.5), Vector3::new(-5.0, 0.5, 9.0));
        let p_c = Vector3::new(0.3, -0.7, 4.0);
        let a_from_c = a_from_b * b_from_c;
        let direct = a_from_b.transform(&b_from_c.transform(&p_c));
        assert!((a_from_c.transform(&p_c) - direct).norm() < 1e-12);
        let id = a_from_c * a_from_c.inverse();
        assert!((id.rotation - Matrix3::identity()).norm() < 1e-12);
        assert!(id.translation.norm() < 1e-12);
        assert!((a_from_b.rvec() - Vector3::new(0.1, 0.2, -0.3)).norm() < 1e-12);
        let m = a_from_b.matrix3x4();
        assert!((m * p_c.push(1.0) - a_from_b.transform(&p_c)).norm() < 1e-12);
    }
}
