//! The articulated hand: a palm of fat capsules, four fingers and a thumb of three phalanges
//! each (capsules whose radius tapers from phalanx to phalanx), posed by fingertip targets
//! through a planar inverse kinematics per finger.
//!
//! Frames: the keyboard frame (X = u right, Y = v toward the typist, Z down into the keys, mm).
//! A finger's chain lies in the vertical plane through its knuckle and its target; the distal
//! joint flexes ⅔ as much as the middle joint (the usual tendon coupling), so one angle and the
//! knuckle's pitch put the tip exactly on any reachable target.

use stereotype_layout::Hand;

use crate::math::{V3, v3};

/// A capsule: the points within `r` of the segment `a`–`b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// One end.
    pub a: V3,
    /// The other end.
    pub b: V3,
    /// Radius (mm).
    pub r: f64,
}

/// Dimensions of one digit: phalanx lengths and radii (mm), knuckle offset in the hand frame.
#[derive(Clone, Copy, Debug)]
struct Digit {
    len: [f64; 3],
    rad: [f64; 3],
    /// Knuckle (base) offset for a right hand: x across (+ toward the little finger), y back
    /// toward the wrist, z down.
    base: V3,
}

/// Average adult digits, thumb first (anthropometric means rounded to the millimetre).
const DIGITS: [Digit; 5] = [
    Digit {
        len: [42.0, 32.0, 26.0],
        rad: [11.0, 9.5, 8.5],
        base: v3(-30.0, 48.0, 8.0),
    },
    Digit {
        len: [42.0, 25.0, 19.0],
        rad: [9.0, 8.2, 7.4],
        base: v3(-17.0, 2.0, 0.0),
    },
    Digit {
        len: [46.0, 28.0, 20.0],
        rad: [9.2, 8.4, 7.6],
        base: v3(1.0, -2.0, -1.0),
    },
    Digit {
        len: [43.0, 27.0, 20.0],
        rad: [8.8, 8.0, 7.2],
        base: v3(18.0, 1.0, 0.0),
    },
    Digit {
        len: [34.0, 20.0, 18.0],
        rad: [8.0, 7.2, 6.6],
        base: v3(33.0, 8.0, 2.0),
    },
];

/// The pose of one hand at one instant: joints of every digit and the capsules to draw.
#[derive(Clone, Debug)]
pub struct HandPose {
    /// Which hand.
    pub hand: Hand,
    /// Joint positions per digit (thumb first): base, two inner joints, tip.
    pub joints: [[V3; 4]; 5],
    /// Tip radius per digit.
    pub tip_radius: [f64; 5],
    /// Capsules (palm, forearm, phalanges).
    pub capsules: Vec<Capsule>,
}

/// A hand's fixed shape (scaled) that can be posed.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// Which hand.
    pub hand: Hand,
    scale: f64,
}

impl HandModel {
    /// A hand of size `scale` (1 = average adult).
    #[must_use]
    pub fn new(hand: Hand, scale: f64) -> HandModel {
        HandModel { hand, scale }
    }

    fn side(&self) -> f64 {
        match self.hand {
            Hand::Right => 1.0,
            Hand::Left => -1.0,
        }
    }

    /// The knuckle (base joint) of digit `d` (0 = thumb) when the hand frame origin is at `palm`.
    #[must_use]
    pub fn base(&self, palm: V3, d: usize) -> V3 {
        let b = DIGITS[d].base;
        palm + v3(b.x * self.side(), b.y, b.z) * self.scale
    }

    /// Tip radius of digit `d`.
    #[must_use]
    pub fn tip_radius(&self, d: usize) -> f64 {
        DIGITS[d].rad[2] * self.scale
    }

    /// Total length of digit `d`.
    #[must_use]
    pub fn reach(&self, d: usize) -> f64 {
        DIGITS[d].len.iter().sum::<f64>() * self.scale
    }

    /// Distance from the knuckle to the tip of digit `d` fully curled (the nearest target
    /// [`solve_chain`] reaches).
    #[must_use]
    pub fn curled_reach(&self, d: usize) -> f64 {
        let len = DIGITS[d].len.map(|l| l * self.scale);
        let (x, z) = chain_extent(len, T_MAX);
        x.hypot(z)
    }

    /// Poses the hand: palm origin at `palm` (between the index and middle knuckles) and each
    /// digit's tip aimed at `targets[d]` (exact when reachable).
    #[must_use]
    pub fn pose(&self, palm: V3, targets: &[V3; 5]) -> HandPose {
        let s = self.scale;
        let mut joints = [[V3::default(); 4]; 5];
        let mut capsules = Vec::with_capacity(22);
        let mut tip_radius = [0.0; 5];
        for d in 0..5 {
            let dig = DIGITS[d];
            let len = dig.len.map(|l| l * s);
            let base = self.base(palm, d);
            joints[d] = solve_chain(base, targets[d], len);
            for i in 0..3 {
                capsules.push(Capsule {
                    a: joints[d][i],
                    b: joints[d][i + 1],
                    r: dig.rad[i] * s,
                });
            }
            tip_radius[d] = dig.rad[2] * s;
        }
        // Palm: three fat capsules from the wrist to the knuckles, a knuckle bar, the forearm.
        let side = self.side();
        let wrist = palm + v3(4.0 * side, 78.0, -6.0) * s;
        for (d, r, off) in [(1, 14.0, -14.0), (2, 15.0, 0.0), (4, 13.0, 14.0)] {
            let w = wrist + v3(off * side, 0.0, 0.0) * s;
            capsules.push(Capsule {
                a: w,
                b: joints[d][0],
                r: r * s,
            });
        }
        capsules.push(Capsule {
            a: joints[1][0],
            b: joints[4][0],
            r: 11.0 * s,
        });
        capsules.push(Capsule {
            a: wrist,
            b: wrist + v3(10.0 * side, 240.0, -80.0) * s,
            r: 27.0 * s,
        });
        HandPose {
            hand: self.hand,
            joints,
            tip_radius,
            capsules,
        }
    }
}

/// The most a finger's middle joint flexes (rad).
const T_MAX: f64 = 1.75;

/// Where a chain of `len` ends relative to its base, along and across its first segment, with
/// the middle joint flexed by `t` and the distal one by ⅔ of that more (0, θ, θ + ⅔θ).
fn chain_extent(len: [f64; 3], t: f64) -> (f64, f64) {
    let a = [0.0, t, t * 5.0 / 3.0];
    let mut x = 0.0;
    let mut z = 0.0;
    for i in 0..3 {
        x += len[i] * a[i].cos();
        z += len[i] * a[i].sin();
    }
    (x, z)
}

/// Places a 3-segment chain from `base` so its tip reaches `target` (or points at it, fully
/// stretched or fully curled, when out of reach). Returns the four joint positions.
#[must_use]
pub fn solve_chain(base: V3, target: V3, len: [f64; 3]) -> [V3; 4] {
    let dvec = target - base;
    let rho = dvec.x.hypot(dvec.y);
    let heading = if rho > 1e-9 {
        v3(dvec.x / rho, dvec.y / rho, 0.0)
    } else {
        v3(0.0, -1.0, 0.0)
    };
    let down = v3(0.0, 0.0, 1.0);
    let dist = rho.hypot(dvec.z);
    let chain = |t: f64| chain_extent(len, t);
    let reach = |t: f64| {
        let (x, z) = chain(t);
        x.hypot(z)
    };
    let theta = if dist >= reach(0.0) {
        0.0
    } else if dist <= reach(T_MAX) {
        T_MAX
    } else {
        let (mut lo, mut hi) = (0.0, T_MAX);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if reach(mid) > dist {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    };
    let (cx, cz) = chain(theta);
    let pitch = dvec.z.atan2(rho) - cz.atan2(cx);
    let a = [pitch, pitch + theta, pitch + theta * 5.0 / 3.0];
    let mut j = [base; 4];
    for i in 0..3 {
        j[i + 1] = j[i] + (heading * a[i].cos() + down * a[i].sin()) * len[i];
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reachable target is hit to 1e-9 mm (bisection to 2⁻⁵⁰ of the angle range), and the
    /// phalanx lengths are kept.
    #[test]
    fn chain_reaches_reachable_targets() {
        let len = [45.0, 28.0, 20.0];
        for t in [
            v3(0.0, -60.0, 30.0),
            v3(10.0, -40.0, 35.0),
            v3(-5.0, -85.0, 10.0),
        ] {
            let j = solve_chain(V3::default(), t, len);
            assert!((j[3] - t).norm() < 1e-9, "{:?} vs {t:?}", j[3]);
            for i in 0..3 {
                assert!(((j[i + 1] - j[i]).norm() - len[i]).abs() < 1e-9);
            }
        }
        // Out of reach: stretched toward the target.
        let j = solve_chain(V3::default(), v3(0.0, -200.0, 0.0), len);
        assert!((j[3] - v3(0.0, -93.0, 0.0)).norm() < 1e-9);
    }
}
