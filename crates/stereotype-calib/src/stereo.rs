//! Stereo calibration (OpenCV `stereoCalibrate`): the rig extrinsics `right_from_left`
//! (R, T), E and F, with the intrinsics of both cameras fixed or refined jointly.
//!
//! Parameters: `[free left intrinsics, free right intrinsics, (rvec, t) of right_from_left,
//! (rvec, t) of left_from_board per view]`. Each board point gives a left residual through
//! `left_from_board` and a right residual through `right_from_left * left_from_board`.
//! Initialisation as OpenCV: per-view planar poses of both cameras, then the component-wise
//! median of the per-view `right_from_left` rotation vectors and translations.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use stereotype_geom::lm::{LmParams, LmProblem, levenberg_marquardt};
use stereotype_geom::{Pose, rotation};

use crate::CalibError;
use crate::camera::Camera;
use crate::mono::{IntrinsicMap, MonoCalibParams, View, planar_pose};

/// Options of [`calibrate_stereo`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoCalibParams {
    /// OpenCV `CALIB_FIX_INTRINSIC` (its default): keep both cameras as given.
    pub fix_intrinsics: bool,
    /// Which intrinsics are free when they are refined (the mono flags).
    pub intrinsic_flags: MonoCalibParams,
    /// Iteration limit (OpenCV: 30 by default; more costs nothing here).
    pub max_iterations: usize,
}

impl Default for StereoCalibParams {
    fn default() -> Self {
        Self {
            fix_intrinsics: true,
            intrinsic_flags: MonoCalibParams::default(),
            max_iterations: 100,
        }
    }
}

/// The result of [`calibrate_stereo`].
#[derive(Clone, Debug)]
pub struct StereoCalibration {
    /// The left camera (the rig's reference).
    pub left: Camera,
    /// The right camera.
    pub right: Camera,
    /// Maps left-camera points into the right camera frame (OpenCV's R, T).
    pub right_from_left: Pose,
    /// Essential matrix `E = [T]_× R` (`x_rᵀ E x_l = 0` for normalised points).
    pub essential: Matrix3<f64>,
    /// Fundamental matrix `F = K_r⁻ᵀ E K_l⁻¹`, scaled so that `F[(2,2)] = 1` (as OpenCV).
    pub fundamental: Matrix3<f64>,
    /// RMS over all left and right points, pixels (OpenCV's returned value).
    pub rms_px: f64,
    /// Per view RMS over that view's left and right points.
    pub per_view_rms_px: Vec<f64>,
    /// Per view board pose in the left camera.
    pub left_from_board: Vec<Pose>,
    /// σ of the baseline components `T` (mm) from the covariance at the optimum.
    pub sigma_t_mm: Vector3<f64>,
}

struct StereoProblem<'a> {
    left: &'a [View],
    right: &'a [View],
    lmap: IntrinsicMap,
    rmap: IntrinsicMap,
    m: usize,
}

impl StereoProblem<'_> {
    fn n(&self) -> usize {
        self.lmap.len() + self.rmap.len() + 6 + 6 * self.left.len()
    }

    /// Calls `f(row, residual, jacobian row pair as (col, d0, d1) entries)` per residual pair.
    fn visit(
        &self,
        x: &DVector<f64>,
        mut f: impl FnMut(usize, [f64; 2], &[(usize, f64, f64)]),
    ) -> bool {
        let (nl, nr) = (self.lmap.len(), self.rmap.len());
        let xs = x.as_slice();
        let cl = self.lmap.camera(&xs[..nl]);
        let cr = self.rmap.camera(&xs[nl..nl + nr]);
        let o = nl + nr;
        let rv = Vector3::new(x[o], x[o + 1], x[o + 2]);
        let trl = Vector3::new(x[o + 3], x[o + 4], x[o + 5]);
        let rrl = rotation::exp(&rv);
        let jl_rl = rotation::left_jacobian(&rv);
        let mut row = 0;
        let mut entries = Vec::with_capacity(32);
        let mut ji = vec![[0.0; 2]; nl.max(nr)];
        for (v, (lv, rvw)) in self.left.iter().zip(self.right).enumerate() {
            let ov = o + 6 + 6 * v;
            let rvec = Vector3::new(x[ov], x[ov + 1], x[ov + 2]);
            let tl = Vector3::new(x[ov + 3], x[ov + 4], x[ov + 5]);
            let rl = rotation::exp(&rvec);
            let jl = rotation::left_jacobian(&rvec);
            for (k, obj) in lv.object.iter().enumerate() {
                let rx = rl * obj.coords;
                let pl = rx + tl;
                let drl = -rotation::skew(&rx) * jl;
                // Left residual.
                let Some((q, dq_dp, dq_di)) = cl.project_with_jacobian(&pl) else {
                    return false;
                };
                entries.clear();
                self.lmap.map_jacobian(&dq_di, &mut ji[..nl]);
                for (c, d) in ji[..nl].iter().enumerate() {
                    entries.push((c, d[0], d[1]));
                }
                let jr = dq_dp * drl;
                for c in 0..3 {
                    entries.push((ov + c, jr[(0, c)], jr[(1, c)]));
                    entries.push((ov + 3 + c, dq_dp[(0, c)], dq_dp[(1, c)]));
                }
                let img = lv.image[k];
                f(row, [q.x - img.x, q.y - img.y], &entries);
                row += 2;
                // Right residual.
                let pr = rrl * pl + trl;
                let Some((q, dq_dp, dq_di)) = cr.project_with_jacobian(&pr) else {
                    return false;
                };
                entries.clear();
                self.rmap.map_jacobian(&dq_di, &mut ji[..nr]);
                for (c, d) in ji[..nr].iter().enumerate() {
                    entries.push((nl + c, d[0], d[1]));
                }
                let d_rig = dq_dp * (-rotation::skew(&(rrl * pl)) * jl_rl);
                let d_view = dq_dp * rrl;
                let d_view_r = d_view * drl;
                for c in 0..3 {
                    entries.push((o + c, d_rig[(0, c)], d_rig[(1, c)]));
                    entries.push((o + 3 + c, dq_dp[(0, c)], dq_dp[(1, c)]));
                    entries.push((ov + c, d_view_r[(0, c)], d_view_r[(1, c)]));
                    entries.push((ov + 3 + c, d_view[(0, c)], d_view[(1, c)]));
                }
                let img = rvw.image[k];
                f(row, [q.x - img.x, q.y - img.y], &entries);
                row += 2;
            }
        }
        true
    }
}

impl LmProblem for StereoProblem<'_> {
    fn num_params(&self) -> usize {
        self.n()
    }
    fn num_residuals(&self) -> usize {
        self.m
    }
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        if !self.visit(x, |row, e, _| {
            out[row] = e[0];
            out[row + 1] = e[1];
        }) {
            out.fill(f64::INFINITY);
        }
    }
    fn jacobian(&self, x: &DVector<f64>, j: &mut DMatrix<f64>) {
        self.visit(x, |row, _, entries| {
            for &(c, d0, d1) in entries {
                j[(row, c)] += d0;
                j[(row + 1, c)] += d1;
            }
        });
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Calibrates a stereo rig from synchronised views of a planar target.
///
/// `left[k]` and `right[k]` must show the same board points in the same order. The cameras
/// are the starting (or, with `fix_intrinsics`, final) intrinsics, e.g. from
/// [`crate::calibrate_mono`].
pub fn calibrate_stereo(
    left: &[View],
    right: &[View],
    left_camera: &Camera,
    right_camera: &Camera,
    params: &StereoCalibParams,
) -> Result<StereoCalibration, CalibError> {
    params.intrinsic_flags.validate()?;
    if left.len() != right.len() {
        return Err(CalibError::Mismatch {
            what: "left/right view counts",
            a: left.len().to_string(),
            b: right.len().to_string(),
        });
    }
    if left.is_empty() {
        return Err(CalibError::TooFew {
            what: "stereo views",
            needed: 1,
            got: 0,
        });
    }
    for (k, (l, r)) in left.iter().zip(right).enumerate() {
        if l.object != r.object || l.image.len() != r.image.len() {
            return Err(CalibError::Mismatch {
                what: "left/right board points of a view",
                a: format!("view {k}: {} points", l.object.len()),
                b: format!("{} points", r.object.len()),
            });
        }
    }
    left_camera.validate()?;
    right_camera.validate()?;
    let mut rigs = Vec::with_capacity(left.len());
    let mut x: Vec<f64> = Vec::new();
    let mut view_x: Vec<f64> = Vec::new();
    for (l, r) in left.iter().zip(right) {
        let pl = planar_pose(left_camera, l)?;
        let pr = planar_pose(right_camera, r)?;
        rigs.push(pr * pl.inverse());
        view_x.extend(pl.rvec().iter().chain(pl.translation.iter()));
    }
    let rv: Vec<Vector3<f64>> = rigs.iter().map(Pose::rvec).collect();
    let init_r = Vector3::new(
        median(rv.iter().map(|v| v.x).collect()),
        median(rv.iter().map(|v| v.y).collect()),
        median(rv.iter().map(|v| v.z).collect()),
    );
    let init_t = Vector3::new(
        median(rigs.iter().map(|p| p.translation.x).collect()),
        median(rigs.iter().map(|p| p.translation.y).collect()),
        median(rigs.iter().map(|p| p.translation.z).collect()),
    );
    let (lmap, rmap) = if params.fix_intrinsics {
        (
            IntrinsicMap::fixed(left_camera),
            IntrinsicMap::fixed(right_camera),
        )
    } else {
        (
            IntrinsicMap::new(left_camera, &params.intrinsic_flags),
            IntrinsicMap::new(right_camera, &params.intrinsic_flags),
        )
    };
    x.extend(lmap.initial());
    x.extend(rmap.initial());
    x.extend(init_r.iter().chain(init_t.iter()));
    x.extend(view_x);
    let npts: usize = left.iter().map(|v| v.object.len()).sum();
    let prob = StereoProblem {
        left,
        right,
        lmap,
        rmap,
        m: 4 * npts,
    };
    let lm = LmParams {
        max_iterations: params.max_iterations,
        ..LmParams::default()
    };
    let rep = levenberg_marquardt(&prob, DVector::from_vec(x), &lm)?;
    let (nl, nr) = (prob.lmap.len(), prob.rmap.len());
    let xs = rep.x.as_slice();
    let lc = prob.lmap.camera(&xs[..nl]);
    let rc = prob.rmap.camera(&xs[nl..nl + nr]);
    let o = nl + nr;
    let right_from_left = Pose::from_rvec_t(
        &Vector3::new(xs[o], xs[o + 1], xs[o + 2]),
        Vector3::new(xs[o + 3], xs[o + 4], xs[o + 5]),
    );
    let mut per_view = Vec::with_capacity(left.len());
    let mut left_from_board = Vec::with_capacity(left.len());
    for (v, (lv, rvw)) in left.iter().zip(right).enumerate() {
        let ov = o + 6 + 6 * v;
        let pl = Pose::from_rvec_t(
            &Vector3::new(xs[ov], xs[ov + 1], xs[ov + 2]),
            Vector3::new(xs[ov + 3], xs[ov + 4], xs[ov + 5]),
        );
        let pr = right_from_left * pl;
        let s = crate::mono::view_sse(&lc, &pl, lv).unwrap_or(f64::INFINITY)
            + crate::mono::view_sse(&rc, &pr, rvw).unwrap_or(f64::INFINITY);
        per_view.push((s / (2 * lv.object.len()) as f64).sqrt());
        left_from_board.push(pl);
    }
    let n = prob.n();
    let s2 = rep.final_cost / (prob.m.saturating_sub(n).max(1)) as f64;
    let sigma_t_mm = match rep.jtj.clone().try_inverse() {
        Some(inv) => Vector3::new(
            (s2 * inv[(o + 3, o + 3)]).max(0.0).sqrt(),
            (s2 * inv[(o + 4, o + 4)]).max(0.0).sqrt(),
            (s2 * inv[(o + 5, o + 5)]).max(0.0).sqrt(),
        ),
        None => Vector3::from_element(f64::NAN),
    };
    let (essential, fundamental) = essential_fundamental(&lc, &rc, &right_from_left);
    Ok(StereoCalibration {
        left: lc,
        right: rc,
        right_from_left,
        essential,
        fundamental,
        rms_px: (rep.final_cost / (2 * npts) as f64).sqrt(),
        per_view_rms_px: per_view,
        left_from_board,
        sigma_t_mm,
    })
}

/// `E = [T]_× R` and `F = K_r⁻ᵀ E K_l⁻¹` (normalised to `F[(2,2)] = 1` when that entry is
/// not tiny, as OpenCV).
pub fn essential_fundamental(
    left: &Camera,
    right: &Camera,
    right_from_left: &Pose,
) -> (Matrix3<f64>, Matrix3<f64>) {
    let e = rotation::skew(&right_from_left.translation) * right_from_left.rotation;
    let kl = left.k().try_inverse().unwrap_or_else(Matrix3::identity);
    let kr = right.k().try_inverse().unwrap_or_else(Matrix3::identity);
    let mut f = kr.transpose() * e * kl;
    if f[(2, 2)].abs() > 1e-12 * f.norm() {
        f /= f[(2, 2)];
    }
    (e, f)
}
