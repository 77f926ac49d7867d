//! Small 3-vector, 3×3 rotation and rigid-pose types (f64), enough for the simulator's own
//! geometry; the rest of the workspace uses `stereotype-geom`.

use std::ops::{Add, Mul, Neg, Sub};

use serde::{Deserialize, Serialize};

/// A 3-vector (millimetres or a direction).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct V3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// Shorthand constructor.
#[inline]
#[must_use]
pub const fn v3(x: f64, y: f64, z: f64) -> V3 {
    V3 { x, y, z }
}

impl V3 {
    /// Dot product.
    #[inline]
    #[must_use]
    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    #[inline]
    #[must_use]
    pub fn cross(self, o: V3) -> V3 {
        v3(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Euclidean length.
    #[inline]
    #[must_use]
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// Unit vector (the zero vector stays zero).
    #[inline]
    #[must_use]
    pub fn normalized(self) -> V3 {
        let n = self.norm();
        if n > 0.0 { self * (1.0 / n) } else { self }
    }
    /// As an array.
    #[must_use]
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    /// Linear interpolation `self + (o − self)·t`.
    #[inline]
    #[must_use]
    pub fn lerp(self, o: V3, t: f64) -> V3 {
        self + (o - self) * t
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline]
    fn add(self, o: V3) -> V3 {
        v3(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for V3 {
    type Output = V3;
    #[inline]
    fn sub(self, o: V3) -> V3 {
        v3(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for V3 {
    type Output = V3;
    #[inline]
    fn mul(self, s: f64) -> V3 {
        v3(self.x * s, self.y * s, self.z * s)
    }
}
impl Neg for V3 {
    type Output = V3;
    #[inline]
    fn neg(self) -> V3 {
        v3(-self.x, -self.y, -self.z)
    }
}

/// A 3×3 matrix, row-major.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct M3(pub [[f64; 3]; 3]);

impl M3 {
    /// The identity.
    pub const IDENTITY: M3 = M3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    /// The matrix whose rows are `a`, `b`, `c`.
    #[must_use]
    pub fn from_rows(a: V3, b: V3, c: V3) -> M3 {
        M3([a.to_array(), b.to_array(), c.to_array()])
    }
    /// Row `i`.
    #[must_use]
    pub fn row(&self, i: usize) -> V3 {
        let r = self.0[i];
        v3(r[0], r[1], r[2])
    }
    /// The transpose (the inverse of a rotation).
    #[must_use]
    pub fn transpose(&self) -> M3 {
        let m = &self.0;
        M3([
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ])
    }
    /// Rotation by `angle` radians about the unit `axis` (Rodrigues).
    #[must_use]
    pub fn rotation(axis: V3, angle: f64) -> M3 {
        let a = axis.normalized();
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        M3([
            [
                t * a.x * a.x + c,
                t * a.x * a.y - s * a.z,
                t * a.x * a.z + s * a.y,
            ],
            [
                t * a.x * a.y + s * a.z,
                t * a.y * a.y + c,
                t * a.y * a.z - s * a.x,
            ],
            [
                t * a.x * a.z - s * a.y,
                t * a.y * a.z + s * a.x,
                t * a.z * a.z + c,
            ],
        ])
    }
    /// The rotation of rotation vector `r` (axis × angle in radians).
    #[must_use]
    pub fn from_rotation_vector(r: V3) -> M3 {
        let n = r.norm();
        if n < 1e-15 {
            M3::IDENTITY
        } else {
            M3::rotation(r, n)
        }
    }
    /// The rotation vector (axis × angle) of a rotation matrix.
    #[must_use]
    pub fn to_rotation_vector(&self) -> V3 {
        let m = &self.0;
        let c = ((m[0][0] + m[1][1] + m[2][2] - 1.0) * 0.5).clamp(-1.0, 1.0);
        let angle = c.acos();
        let w = v3(m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]);
        let s = angle.sin();
        if s.abs() < 1e-12 {
            return V3::default();
        }
        w * (angle / (2.0 * s))
    }
}

impl Mul<V3> for M3 {
    type Output = V3;
    #[inline]
    fn mul(self, p: V3) -> V3 {
        let m = &self.0;
        v3(
            m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z,
            m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z,
            m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z,
        )
    }
}
impl Mul for M3 {
    type Output = M3;
    fn mul(self, o: M3) -> M3 {
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| self.0[i][k] * o.0[k][j]).sum();
            }
        }
        M3(r)
    }
}

/// A rigid transform `a_from_b`: `p_a = r · p_b + t` (millimetres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation.
    pub r: M3,
    /// Translation (mm).
    pub t: V3,
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose {
        r: M3::IDENTITY,
        t: V3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
    };
    /// Applies the transform to a point.
    #[inline]
    #[must_use]
    pub fn apply(&self, p: V3) -> V3 {
        self.r * p + self.t
    }
    /// The inverse (`b_from_a`).
    #[must_use]
    pub fn inverse(&self) -> Pose {
        let rt = self.r.transpose();
        Pose {
            r: rt,
            t: -(rt * self.t),
        }
    }
    /// Composition `a_from_c = self (a_from_b) ∘ o (b_from_c)`.
    #[must_use]
    pub fn compose(&self, o: &Pose) -> Pose {
        Pose {
            r: self.r * o.r,
            t: self.r * o.t + self.t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_round_trips_and_pose_inverts() {
        let r = v3(0.1, -0.2, 0.3);
        let m = M3::from_rotation_vector(r);
        let back = m.to_rotation_vector();
        assert!((back - r).norm() < 1e-12, "{back:?}");
        let p = Pose {
            r: m,
            t: v3(1.0, 2.0, 3.0),
        };
        let x = v3(5.0, -7.0, 11.0);
        assert!((p.inverse().apply(p.apply(x)) - x).norm() < 1e-12);
        assert!((p.compose(&p.inverse()).t).norm() < 1e-12);
    }
}
