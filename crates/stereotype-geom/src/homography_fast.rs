//! Allocation-free homography kernels behind [`crate::robust_homography`]'s fast path.
//!
//! - [`solve4`]: the minimal four-point homography by Gaussian elimination with partial
//!   pivoting on the 8 × 8 system with `h₃₃ = 1`, in Hartley-normalised coordinates (the
//!   normalisation keeps every entry of order one, so the pivot test is scale free). A sample
//!   whose normalised system has a pivot below [`PIVOT_TOLERANCE`] is degenerate.
//! - [`refine_lm`]: Levenberg–Marquardt on the forward transfer error over the eight free
//!   entries (`h₃₃ = 1` in normalised coordinates, as OpenCV's `HomographyRefineCallback`),
//!   accumulating `JᵀJ` (8 × 8) directly from the two five-entry Jacobian rows of each point:
//!   no dense Jacobian, no heap allocation.
//!
//! Both return `H` mapping pixels to pixels, scaled to `‖H‖_F = 1`, `H₃₃ ≥ 0` (the convention
//! of [`crate::homography`]).

// `!(x > t)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix3, SMatrix, SVector};

use crate::robust_homography::Correspondence;

/// Relative pivot size below which the normalised four-point system counts as singular
/// (collinear or coincident points). Normalised coordinates are O(1), so the largest entry of
/// a well-posed system is O(1) too.
pub(crate) const PIVOT_TOLERANCE: f64 = 1e-9;

/// The similarity `p' = s·(p − c)` moving the centroid to the origin and the mean distance
/// to √2 (Hartley).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sim {
    s: f64,
    cx: f64,
    cy: f64,
}

impl Sim {
    /// Of the source (`dst == false`) or destination points; `None` when they coincide.
    pub(crate) fn of(data: &[Correspondence], dst: bool) -> Option<Self> {
        let pick = |c: &Correspondence| if dst { (c.1.x, c.1.y) } else { (c.0.x, c.0.y) };
        let n = data.len() as f64;
        let (mut cx, mut cy) = (0.0, 0.0);
        for c in data {
            let (x, y) = pick(c);
            cx += x;
            cy += y;
        }
        cx /= n;
        cy /= n;
        let mut d = 0.0;
        for c in data {
            let (x, y) = pick(c);
            d += ((x - cx) * (x - cx) + (y - cy) * (y - cy)).sqrt();
        }
        d /= n;
        if !(d.is_finite() && d > 1e-300) {
            return None;
        }
        Some(Self {
            s: std::f64::consts::SQRT_2 / d,
            cx,
            cy,
        })
    }

    #[inline]
    fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        (self.s * (x - self.cx), self.s * (y - self.cy))
    }

    fn matrix(&self) -> Matrix3<f64> {
        let s = self.s;
        Matrix3::new(s, 0.0, -s * self.cx, 0.0, s, -s * self.cy, 0.0, 0.0, 1.0)
    }

    fn inverse(&self) -> Matrix3<f64> {
        let i = 1.0 / self.s;
        Matrix3::new(i, 0.0, self.cx, 0.0, i, self.cy, 0.0, 0.0, 1.0)
    }
}

/// `‖H‖_F = 1`, `H₃₃ ≥ 0`; `None` for a non-finite or singular matrix.
fn finish(h: Matrix3<f64>) -> Option<Matrix3<f64>> {
    let n = h.norm();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    let h = h / n;
    let h = if h[(2, 2)] < 0.0 { -h } else { h };
    (h.determinant().abs() > 1e-12).then_some(h)
}

/// The homography of four correspondences (`dst ~ H·src`), `None` when degenerate.
pub(crate) fn solve4(s: &[Correspondence]) -> Option<Matrix3<f64>> {
    if s.len() != 4 {
        return None;
    }
    let ts = Sim::of(s, false)?;
    let td = Sim::of(s, true)?;
    let mut a = [[0.0f64; 9]; 8];
    for (i, c) in s.iter().enumerate() {
        let (x, y) = ts.apply(c.0.x, c.0.y);
        let (u, v) = td.apply(c.1.x, c.1.y);
        a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -x * u, -y * u, u];
        a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -x * v, -y * v, v];
    }
    for col in 0..8 {
        let mut piv = col;
        let mut best = a[col][col].abs();
        for (r, row) in a.iter().enumerate().skip(col + 1) {
            if row[col].abs() > best {
                best = row[col].abs();
                piv = r;
            }
        }
        if !(best > PIVOT_TOLERANCE) {
            return None;
        }
        a.swap(col, piv);
        let inv = 1.0 / a[col][col];
        let pivot_row = a[col];
        for row in a.iter_mut().skip(col + 1) {
            let f = row[col] * inv;
            if f != 0.0 {
                for k in col..9 {
                    row[k] -= f * pivot_row[k];
                }
            }
        }
    }
    let mut h = [0.0f64; 9];
    h[8] = 1.0;
    for r in (0..8).rev() {
        let mut acc = a[r][8];
        for k in r + 1..8 {
            acc -= a[r][k] * h[k];
        }
        h[r] = acc / a[r][r];
    }
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    finish(td.inverse() * hn * ts.matrix())
}

/// Accumulates `JᵀJ` (upper triangle) and `Jᵀr` for one residual `r` whose Jacobian row has
/// the five non-zeros `j` at `idx`.
#[inline]
fn accumulate(jtj: &mut [[f64; 8]; 8], g: &mut [f64; 8], idx: [usize; 5], j: [f64; 5], r: f64) {
    for a in 0..5 {
        let ja = j[a];
        g[idx[a]] += ja * r;
        for b in a..5 {
            jtj[idx[a]][idx[b]] += ja * j[b];
        }
    }
}

/// The data in normalised coordinates, computed once per refinement.
fn normalised(data: &[Correspondence], ts: &Sim, td: &Sim, out: &mut Vec<[f64; 4]>) {
    out.clear();
    out.extend(data.iter().map(|c| {
        let (x, y) = ts.apply(c.0.x, c.0.y);
        let (u, v) = td.apply(c.1.x, c.1.y);
        [x, y, u, v]
    }));
}

/// `Σ‖π(H·p) − q‖²` over normalised points, with `JᵀJ`/`Jᵀr` when `jac` is given; ∞ when a
/// point maps to (numerical) infinity.
fn eval(p: &[f64; 8], pts: &[[f64; 4]], jac: Option<(&mut [[f64; 8]; 8], &mut [f64; 8])>) -> f64 {
    let mut cost = 0.0;
    match jac {
        None => {
            for &[x, y, u, v] in pts {
                let w = p[6] * x + p[7] * y + 1.0;
                if w.abs() < 1e-12 {
                    return f64::INFINITY;
                }
                let iw = 1.0 / w;
                let ru = (p[0] * x + p[1] * y + p[2]) * iw - u;
                let rv = (p[3] * x + p[4] * y + p[5]) * iw - v;
                cost += ru * ru + rv * rv;
            }
        }
        Some((jtj, g)) => {
            *jtj = [[0.0; 8]; 8];
            *g = [0.0; 8];
            for &[x, y, u, v] in pts {
                let w = p[6] * x + p[7] * y + 1.0;
                if w.abs() < 1e-12 {
                    return f64::INFINITY;
                }
                let iw = 1.0 / w;
                let pu = (p[0] * x + p[1] * y + p[2]) * iw;
                let pv = (p[3] * x + p[4] * y + p[5]) * iw;
                let (ru, rv) = (pu - u, pv - v);
                cost += ru * ru + rv * rv;
                let (xw, yw) = (x * iw, y * iw);
                accumulate(
                    jtj,
                    g,
                    [0, 1, 2, 6, 7],
                    [xw, yw, iw, -pu * xw, -pu * yw],
                    ru,
                );
                accumulate(
                    jtj,
                    g,
                    [3, 4, 5, 6, 7],
                    [xw, yw, iw, -pv * xw, -pv * yw],
                    rv,
                );
            }
        }
    }
    if cost.is_nan() { f64::INFINITY } else { cost }
}

/// Levenberg–Marquardt on `Σ‖π(H·src) − dst‖²` from `h`, at most `max_iterations` steps
/// (Marquardt's scaled damping, as [`crate::lm`]). `None` when fewer than 4 points, the
/// points coincide, `h` maps the source centroid to infinity, or the start is not finite.
pub(crate) fn refine_lm(
    h: &Matrix3<f64>,
    data: &[Correspondence],
    max_iterations: usize,
    scratch: &mut Vec<[f64; 4]>,
) -> Option<Matrix3<f64>> {
    if data.len() < 4 {
        return None;
    }
    let ts = Sim::of(data, false)?;
    let td = Sim::of(data, true)?;
    let hn = td.matrix() * h * ts.inverse();
    let h22 = hn[(2, 2)];
    if !(h22.abs() > 1e-8 * hn.norm()) {
        return None;
    }
    let hn = hn / h22;
    let mut p = [
        hn[(0, 0)],
        hn[(0, 1)],
        hn[(0, 2)],
        hn[(1, 0)],
        hn[(1, 1)],
        hn[(1, 2)],
        hn[(2, 0)],
        hn[(2, 1)],
    ];
    normalised(data, &ts, &td, scratch);
    let pts = &scratch[..];
    let mut jtj = [[0.0; 8]; 8];
    let mut g = [0.0; 8];
    let mut cost = eval(&p, pts, Some((&mut jtj, &mut g)));
    if !cost.is_finite() {
        return None;
    }
    let mut lambda = 1e-3;
    let mut steps = 0;
    while steps < max_iterations && cost > 0.0 {
        steps += 1;
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        for i in 0..8 {
            for j in i..8 {
                a[(i, j)] = jtj[i][j];
                a[(j, i)] = jtj[i][j];
            }
            a[(i, i)] += lambda * jtj[i][i].max(1e-12);
        }
        let b = -SVector::<f64, 8>::from_column_slice(&g);
        let Some(delta) = a.cholesky().map(|c| c.solve(&b)) else {
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
            continue;
        };
        let cand: [f64; 8] = std::array::from_fn(|i| p[i] + delta[i]);
        let new_cost = eval(&cand, pts, None);
        if new_cost.is_finite() && new_cost <= cost {
            let rel = (cost - new_cost) / cost;
            p = cand;
            cost = eval(&p, pts, Some((&mut jtj, &mut g)));
            lambda = (lambda / 10.0).max(1e-15);
            if rel < 1e-12 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
        }
    }
    let hn = Matrix3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0);
    finish(td.inverse() * hn * ts.matrix())
}

#[cfg(test)]
mod tests {
    //! The four-point solve is exact up to rounding (1e-9 after scale normalisation, as
    //! `homography::dlt`'s test); LM from a perturbed start on exact data converges back to the
    //! truth (to 1e-9: the optimum is the truth and the cost is zero there) and on noisy data
    //! its cost is no larger than the normalised DLT's (it descends from it).
    use nalgebra::Point2;
    use rand::RngExt;

    use super::*;
    use crate::homography::{dlt, rms_transfer_error, transfer};

    fn truth() -> Matrix3<f64> {
        let h = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-4, -2e-4, 1.0);
        h / h.norm()
    }

    #[test]
    fn four_points_exact_and_degenerate() {
        let h = truth();
        let src = [
            Point2::new(0.0, 0.0),
            Point2::new(200.0, 10.0),
            Point2::new(210.0, 170.0),
            Point2::new(-5.0, 160.0),
        ];
        let data: Vec<Correspondence> = src
            .iter()
            .map(|p| (*p, transfer(&h, p).unwrap_or(*p)))
            .collect();
        let est = solve4(&data).unwrap_or_else(Matrix3::zeros);
        assert!((est - h).norm() < 1e-9, "{est} vs {h}");
        let line: Vec<Correspondence> = (0..4)
            .map(|i| {
                let p = Point2::new(f64::from(i), 2.0 * f64::from(i));
                (p, p)
            })
            .collect();
        assert!(solve4(&line).is_none());
        let same = vec![(Point2::new(1.0, 1.0), Point2::new(2.0, 2.0)); 4];
        assert!(solve4(&same).is_none());
    }

    #[test]
    fn lm_converges_and_descends() {
        let h = truth();
        let mut rng = stereotype_testkit::rng(11);
        let src: Vec<Point2<f64>> = (0..60)
            .map(|_| Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)))
            .collect();
        let exact: Vec<Correspondence> = src
            .iter()
            .map(|p| (*p, transfer(&h, p).unwrap_or(*p)))
            .collect();
        let mut start = h;
        start[(0, 2)] += 0.05;
        start[(2, 0)] += 2e-6;
        let mut scratch = Vec::new();
        let r = refine_lm(&start, &exact, 20, &mut scratch).unwrap_or_else(Matrix3::zeros);
        assert!((r - h).norm() < 1e-9, "{}", (r - h).norm());
        let noisy: Vec<Correspondence> = exact
            .iter()
            .map(|c| {
                let q = Point2::new(
                    c.1.x + rng.random_range(-0.8..0.8),
                    c.1.y + rng.random_range(-0.8..0.8),
                );
                (c.0, q)
            })
            .collect();
        let (s, d): (Vec<_>, Vec<_>) = noisy.iter().copied().unzip();
        let h0 = dlt(&s, &d).unwrap_or(h);
        let r = refine_lm(&h0, &noisy, 20, &mut scratch).unwrap_or(h0);
        let (e0, e1) = (
            rms_transfer_error(&h0, &s, &d),
            rms_transfer_error(&r, &s, &d),
        );
        assert!(e1 <= e0 + 1e-12, "{e1} > {e0}");
        assert!(e1 <= rms_transfer_error(&h, &s, &d) + 1e-9);
    }
}
