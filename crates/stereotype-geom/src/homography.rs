//! Plane-to-plane homographies: normalised DLT and nonlinear refinement.
//!
//! A homography `H` (3×3, defined up to scale) maps `src` to `dst`: `dst ~ H·[src; 1]`.
//!
//! - [`dlt`] is Hartley's normalised direct linear transform from ≥ 4 correspondences (the
//!   minimal solver to use inside RANSAC: it returns `Err(GeomError::Degenerate { .. })` for
//!   collinear or coincident configurations instead of a meaningless matrix).
//! - [`refine`] minimises the squared transfer error `Σ‖π(H·src) − dst‖²` with
//!   Levenberg–Marquardt (OpenCV `findHomography`'s final step).
//! - [`find_homography`] is both in sequence (no outlier rejection: use the crate's RANSAC).
//! - [`transfer`] applies `H` to a point (`None` at infinity).
//!
//! Results are scaled so that `‖H‖_F = 1` and `H[(2,2)] ≥ 0`.

use nalgebra::{DMatrix, DVector, Matrix3, Point2, SMatrix, Vector3};

use crate::GeomError;
use crate::lm::{LmParams, LmProblem, levenberg_marquardt};

/// Ratio of the 8th to the 1st singular value of the normalised DLT system below which the
/// solution is not unique (the configuration is degenerate).
const RANK_TOLERANCE: f64 = 1e-9;

/// Applies `h` to `p`; `None` when the image is at (or numerically near) infinity.
pub fn transfer(h: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let v = h * Vector3::new(p.x, p.y, 1.0);
    let scale = h.abs().max() * (p.x.abs() + p.y.abs() + 1.0);
    if v.z.abs() <= 1e-14 * scale {
        return None;
    }
    Some(Point2::new(v.x / v.z, v.y / v.z))
}

/// Hartley normalisation: the similarity moving the centroid to the origin and the mean
/// distance to √2. `None` when all points coincide or a value is non-finite.
fn normalisation(pts: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    let n = pts.len() as f64;
    let (mut cx, mut cy) = (0.0, 0.0);
    for p in pts {
        cx += p.x;
        cy += p.y;
    }
    cx /= n;
    cy /= n;
    let mean_dist = pts
        .iter()
        .map(|p| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if !(mean_dist.is_finite() && mean_dist > 1e-300) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_dist;
    Some(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

fn check_inputs(
    what: &'static str,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<(), GeomError> {
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what,
            a: src.len(),
            b: dst.len(),
        });
    }
    if src.len() < 4 {
        return Err(GeomError::TooFewPoints {
            what,
            needed: 4,
            got: src.len(),
        });
    }
    if src
        .iter()
        .chain(dst)
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GeomError::NonFinite { what });
    }
    Ok(())
}

fn normalise_scale(h: Matrix3<f64>) -> Matrix3<f64> {
    let n = h.norm();
    let h = if n > 0.0 { h / n } else { h };
    if h[(2, 2)] < 0.0 { -h } else { h }
}

/// Normalised DLT homography from `src` to `dst` (≥ 4 correspondences).
///
/// Errors: fewer than 4 points, unequal lengths, non-finite values, or a degenerate
/// configuration (coincident points, three of four collinear, all collinear): `Degenerate`.
pub fn dlt(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Result<Matrix3<f64>, GeomError> {
    const WHAT: &str = "homography dlt";
    check_inputs(WHAT, src, dst)?;
    let degenerate = |reason: &str| GeomError::Degenerate {
        what: WHAT,
        reason: reason.into(),
    };
    let ts = normalisation(src).ok_or_else(|| degenerate("source points coincide"))?;
    let td = normalisation(dst).ok_or_else(|| degenerate("destination points coincide"))?;
    // Accumulate AᵀA (9×9) would square the condition number; instead build A with at least
    // 9 rows (zero padding for the minimal case) so the thin SVD exposes the null vector.
    let rows = (2 * src.len()).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let s = ts * Vector3::new(s.x, s.y, 1.0);
        let d = td * Vector3::new(d.x, d.y, 1.0);
        let (x, y, u, v) = (s.x, s.y, d.x, d.y);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for k in 0..9 {
            a[(2 * i, k)] = r0[k];
            a[(2 * i + 1, k)] = r1[k];
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.ok_or_else(|| degenerate("SVD failed"))?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    let (largest, second_smallest, smallest) = (sv[order[0]], sv[order[7]], order[8]);
    if second_smallest.is_nan() || second_smallest <= RANK_TOLERANCE * largest {
        return Err(degenerate(
            "correspondences do not determine a unique homography (collinear points?)",
        ));
    }
    let h = vt.row(smallest);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let td_inv = td
        .try_inverse()
        .ok_or_else(|| degenerate("normalisation not invertible"))?;
    let hm = td_inv * hn * ts;
    if hm.determinant().abs() <= 1e-12 * hm.norm().powi(3) {
        return Err(degenerate("estimated homography is singular"));
    }
    Ok(normalise_scale(hm))
}

struct TransferProblem<'a> {
    src: &'a [Point2<f64>],
    dst: &'a [Point2<f64>],
}

impl TransferProblem<'_> {
    fn project(h: &DVector<f64>, p: &Point2<f64>) -> (f64, f64, f64, f64, f64) {
        let u = h[0] * p.x + h[1] * p.y + h[2];
        let v = h[3] * p.x + h[4] * p.y + h[5];
        let w = h[6] * p.x + h[7] * p.y + h[8];
        let w = if w.abs() < 1e-300 { 1e-300 } else { w };
        (u / w, v / w, u, v, w)
    }
}

impl LmProblem for TransferProblem<'_> {
    fn num_params(&self) -> usize {
        9
    }
    fn num_residuals(&self) -> usize {
        2 * self.src.len()
    }
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        for (i, (s, d)) in self.src.iter().zip(self.dst).enumerate() {
            let (px, py, ..) = Self::project(x, s);
            out[2 * i] = px - d.x;
            out[2 * i + 1] = py - d.y;
        }
    }
    fn jacobian(&self, x: &DVector<f64>, j: &mut DMatrix<f64>) {
        for (i, s) in self.src.iter().enumerate() {
            let (px, py, _, _, w) = Self::project(x, s);
            let iw = 1.0 / w;
            let row0: SMatrix<f64, 1, 9> = SMatrix::from_row_slice(&[
                s.x * iw,
                s.y * iw,
                iw,
                0.0,
                0.0,
                0.0,
                -px * s.x * iw,
                -px * s.y * iw,
                -px * iw,
            ]);
            let row1: SMatrix<f64, 1, 9> = SMatrix::from_row_slice(&[
                0.0,
                0.0,
                0.0,
                s.x * iw,
                s.y * iw,
                iw,
                -py * s.x * iw,
                -py * s.y * iw,
                -py * iw,
            ]);
            j.row_mut(2 * i).copy_from(&row0);
            j.row_mut(2 * i + 1).copy_from(&row1);
        }
    }
}

/// Refines `h` by minimising `Σ‖π(H·src) − dst‖²` (pixels², in `dst`'s units).
///
/// Errors: as [`dlt`]'s input checks, or a failed solver.
pub fn refine(
    h: &Matrix3<f64>,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &LmParams,
) -> Result<Matrix3<f64>, GeomError> {
    check_inputs("homography refine", src, dst)?;
    let h = normalise_scale(*h);
    let x0 = DVector::from_iterator(9, h.transpose().iter().copied());
    let report = levenberg_marquardt(&TransferProblem { src, dst }, x0, params)?;
    let x = report.x;
    Ok(normalise_scale(Matrix3::new(
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8],
    )))
}

/// [`dlt`] followed by [`refine`] with default [`LmParams`] (all points are inliers).
pub fn find_homography(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<Matrix3<f64>, GeomError> {
    let h = dlt(src, dst)?;
    refine(&h, src, dst, &LmParams::default())
}

/// RMS transfer error `sqrt(mean ‖π(H·src) − dst‖²)`; points mapped to infinity count as
/// `f64::INFINITY`.
pub fn rms_transfer_error(h: &Matrix3<f64>, src: &[Point2<f64>], dst: &[Point2<f64>]) -> f64 {
    let n = src.len().min(dst.len());
    if n == 0 {
        return 0.0;
    }
    let mut s = 0.0;
    for (a, b) in src.iter().zip(dst) {
        match transfer(h, a) {
            Some(q) => s += (q - b).norm_squared(),
            None => return f64::INFINITY,
        }
    }
    (s / n as f64).sqrt()
}

#[cfg(test)]
mod tests {
    //! Exact correspondences from a known homography are recovered to 1e-9 (relative, after
    //! scale normalisation): DLT in normalised coordinates is well conditioned and only f64
    //! rounding remains. With uniform ±0.8 px noise the refined transfer RMS must not exceed
    //! the DLT one (LM descends) nor the error of the true homography (it is the LS optimum).
    use super::*;
    use rand::RngExt;

    fn truth() -> Matrix3<f64> {
        normalise_scale(Matrix3::new(
            1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-4, -2e-4, 1.0,
        ))
    }

    fn grid() -> Vec<Point2<f64>> {
        (0..6)
            .flat_map(|i| (0..5).map(move |j| Point2::new(40.0 * i as f64, 35.0 * j as f64)))
            .collect()
    }

    #[test]
    fn exact_recovery_minimal_and_overdetermined() {
        let h = truth();
        let src = grid();
        let dst: Vec<_> = src.iter().map(|p| transfer(&h, p).unwrap()).collect();
        let est = dlt(&src, &dst).unwrap();
        assert!((est - h).norm() < 1e-9, "{est} vs {h}");
        let four = [src[0], src[5], src[24], src[29]];
        let four_d: Vec<_> = four.iter().map(|p| transfer(&h, p).unwrap()).collect();
        let est4 = dlt(&four, &four_d).unwrap();
        assert!((est4 - h).norm() < 1e-9);
    }

    #[test]
    fn refinement_reduces_noisy_error() {
        let h = truth();
        let src = grid();
        let mut rng = stereotype_testkit::rng(7);
        let dst: Vec<_> = src
            .iter()
            .map(|p| {
                let q = transfer(&h, p).unwrap();
                Point2::new(
                    q.x + rng.random_range(-0.8..0.8),
                    q.y + rng.random_range(-0.8..0.8),
                )
            })
            .collect();
        let d = dlt(&src, &dst).unwrap();
        let r = refine(&d, &src, &dst, &LmParams::default()).unwrap();
        let (ed, er) = (
            rms_transfer_error(&d, &src, &dst),
            rms_transfer_error(&r, &src, &dst),
        );
        assert!(er <= ed + 1e-12, "{er} > {ed}");
        // The least-squares optimum cannot be worse than the generating homography.
        let et = rms_transfer_error(&h, &src, &dst);
        assert!(er <= et + 1e-9, "{er} > truth {et}");
    }

    #[test]
    fn degenerate_inputs_are_reported() {
        let line: Vec<_> = (0..6)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(matches!(
            dlt(&line, &line),
            Err(GeomError::Degenerate { .. })
        ));
        let same = vec![Point2::new(1.0, 1.0); 5];
        assert!(matches!(
            dlt(&same, &same),
            Err(GeomError::Degenerate { .. })
        ));
        let three = &grid()[..3];
        assert!(matches!(
            dlt(three, three),
            Err(GeomError::TooFewPoints { .. })
        ));
        let g = grid();
        assert!(matches!(
            dlt(&g, &g[..5]),
            Err(GeomError::LengthMismatch { .. })
        ));
        // Three of four collinear.
        let bad = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(0.0, 1.0),
        ];
        assert!(dlt(&bad, &bad).is_err());
        let nan = [Point2::new(f64::NAN, 0.0), g[1], g[2], g[3]];
        assert!(matches!(
            dlt(&nan, &g[..4]),
            Err(GeomError::NonFinite { .. })
        ));
    }
}
