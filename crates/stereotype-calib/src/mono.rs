//! Zhang's planar-target calibration of one camera (OpenCV `calibrateCameraExtended`).
//!
//! Pipeline:
//! 1. A normalised-DLT homography per view (board plane → pixels, [`stereotype_geom::homography`]).
//! 2. Closed-form focal lengths with the principal point at the image centre, as OpenCV's
//!    `initIntrinsicParams2D` does (Zhang's orthogonality constraints `h1ᵀωh2 = 0`,
//!    `h1ᵀωh1 = h2ᵀωh2` with `ω = diag(1/fx², 1/fy², 1)` after centring), unless an intrinsic
//!    guess is given.
//! 3. Per-view extrinsics from the homography (`[r1 r2 t] ∝ K⁻¹H`, projected onto SO(3)), refined
//!    by a 6-parameter Levenberg–Marquardt on reprojection error.
//! 4. Levenberg–Marquardt over all intrinsics and all poses with analytic Jacobians. The normal
//!    equations are accumulated per view block (shared intrinsics × that view's pose), never
//!    forming the full Jacobian.
//! 5. RMS (`sqrt(Σ‖e‖² / N)` over all points, as OpenCV), per-view RMS, the standard deviation of
//!    every estimated parameter `σ_i = sqrt(s²·[(JᵀJ)⁻¹]_ii)` with `s² = Σ‖e‖² / (2N − n)`
//!    (OpenCV's `stdDeviationsIntrinsics`), and views whose RMS is an outlier.

use nalgebra::{DMatrix, DVector, Matrix3, Point2, Point3, SMatrix, Vector3};
use stereotype_core::Size;
use stereotype_geom::lm::{LmParams, LmProblem, levenberg_marquardt};
use stereotype_geom::{Pose, homography, rotation};

use crate::CalibError;
use crate::camera::{Camera, DistortionModel, MAX_PARAMS};

/// One view of a planar target: board points (Z = 0, millimetres) and their pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Target points in the board frame (`z` must be 0).
    pub object: Vec<Point3<f64>>,
    /// The detected pixels, same order.
    pub image: Vec<Point2<f64>>,
}

/// The inner-corner positions of a `cols × rows` chessboard with `square_mm` squares, in
/// OpenCV's order (row by row, x fastest): `(j·s, i·s, 0)`.
pub fn chessboard_points(cols: usize, rows: usize, square_mm: f64) -> Vec<Point3<f64>> {
    (0..rows)
        .flat_map(|i| {
            (0..cols).map(move |j| Point3::new(j as f64 * square_mm, i as f64 * square_mm, 0.0))
        })
        .collect()
}

/// OpenCV's calibration flags as typed options, plus the outlier policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonoCalibParams {
    /// The distortion model (OpenCV default: `k1 k2 p1 p2 k3`; `CALIB_RATIONAL_MODEL` →
    /// [`DistortionModel::Rational`]).
    pub model: DistortionModel,
    /// `CALIB_FIX_PRINCIPAL_POINT`: keep `cx, cy` at the image centre (or the guess).
    pub fix_principal_point: bool,
    /// `CALIB_FIX_ASPECT_RATIO`: keep `fx / fy` at its initial value (1, or the guess's).
    pub fix_aspect_ratio: bool,
    /// `CALIB_ZERO_TANGENT_DIST`: `p1 = p2 = 0` (Brown–Conrady / rational only).
    pub zero_tangential: bool,
    /// `CALIB_FIX_K3`: keep `k3` at 0 (or the guess).
    pub fix_k3: bool,
    /// `CALIB_USE_INTRINSIC_GUESS`: start from the camera passed to [`calibrate_mono`].
    pub use_intrinsic_guess: bool,
    /// A view is an outlier when its RMS exceeds this multiple of the median view RMS
    /// (not in OpenCV; 3 flags views far worse than the rest).
    pub outlier_factor: f64,
    /// Drop outlier views and calibrate again (once).
    pub reject_outliers: bool,
    /// Iteration limit of the final optimisation (OpenCV: 30; more costs nothing here).
    pub max_iterations: usize,
}

impl Default for MonoCalibParams {
    fn default() -> Self {
        Self {
            model: DistortionModel::BrownConrady,
            fix_principal_point: false,
            fix_aspect_ratio: false,
            zero_tangential: false,
            fix_k3: false,
            use_intrinsic_guess: false,
            outlier_factor: 3.0,
            reject_outliers: false,
            max_iterations: 100,
        }
    }
}

impl MonoCalibParams {
    /// Checks ranges and combinations.
    pub fn validate(&self) -> Result<(), CalibError> {
        if !(self.outlier_factor.is_finite() && self.outlier_factor > 1.0) {
            return Err(CalibError::InvalidParam {
                name: "outlier_factor",
                got: self.outlier_factor.to_string(),
                expected: "a finite value > 1",
            });
        }
        if self.max_iterations == 0 {
            return Err(CalibError::InvalidParam {
                name: "max_iterations",
                got: "0".into(),
                expected: ">= 1",
            });
        }
        Ok(())
    }
}

/// The result of [`calibrate_mono`].
#[derive(Clone, Debug)]
pub struct MonoCalibration {
    /// The estimated camera.
    pub camera: Camera,
    /// Per input view: the board pose in the camera frame (`None` for rejected views).
    pub camera_from_board: Vec<Option<Pose>>,
    /// RMS reprojection error over all points of the used views, pixels.
    pub rms_px: f64,
    /// Per input view RMS (pixels; computed for rejected views too, with the final camera and
    /// that view's own refined pose).
    pub per_view_rms_px: Vec<f64>,
    /// Standard deviation of each intrinsic parameter, in [`Camera::params`] order (0 for
    /// fixed parameters; `fy` of a fixed aspect ratio gets `ratio·σ_fx`).
    pub sigma: Vec<f64>,
    /// Views whose RMS exceeds `outlier_factor × median` (before any rejection).
    pub outliers: Vec<usize>,
    /// Views dropped by `reject_outliers`.
    pub rejected: Vec<usize>,
    /// Iterations of the final optimisation.
    pub iterations: usize,
}

/// Which intrinsics are free and how the fixed aspect ratio couples `fy` to `fx`.
#[derive(Clone, Debug)]
pub(crate) struct IntrinsicMap {
    pub(crate) model: DistortionModel,
    pub(crate) base: Vec<f64>,
    pub(crate) free: Vec<usize>,
    pub(crate) aspect: Option<f64>,
}

impl IntrinsicMap {
    pub(crate) fn new(cam: &Camera, p: &MonoCalibParams) -> Self {
        let base = cam.params();
        let mut free = Vec::new();
        let aspect = p.fix_aspect_ratio.then(|| cam.fy / cam.fx);
        free.push(0);
        if aspect.is_none() {
            free.push(1);
        }
        if !p.fix_principal_point {
            free.extend([2, 3]);
        }
        let nd = cam.model.num_coeffs();
        for k in 0..nd {
            let brown = matches!(
                cam.model,
                DistortionModel::BrownConrady | DistortionModel::Rational
            );
            if brown && p.zero_tangential && (k == 2 || k == 3) {
                continue;
            }
            if brown && p.fix_k3 && k == 4 {
                continue;
            }
            free.push(4 + k);
        }
        Self {
            model: cam.model,
            base,
            free,
            aspect,
        }
    }

    /// A map with every intrinsic fixed.
    pub(crate) fn fixed(cam: &Camera) -> Self {
        Self {
            model: cam.model,
            base: cam.params(),
            free: Vec::new(),
            aspect: None,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.free.len()
    }

    pub(crate) fn camera(&self, x: &[f64]) -> Camera {
        let mut p = self.base.clone();
        for (k, &i) in self.free.iter().enumerate() {
            p[i] = x[k];
        }
        if let Some(a) = self.aspect {
            p[1] = a * p[0];
        }
        Camera::from_params(self.model, &p).unwrap_or(Camera {
            model: self.model,
            fx: f64::NAN,
            fy: f64::NAN,
            cx: f64::NAN,
            cy: f64::NAN,
            dist: [f64::NAN; 8],
        })
    }

    pub(crate) fn initial(&self) -> Vec<f64> {
        self.free.iter().map(|&i| self.base[i]).collect()
    }

    /// Maps `dq/d(full intrinsics)` to `dq/d(free intrinsics)` into `out` (2 × len).
    pub(crate) fn map_jacobian(&self, full: &SMatrix<f64, 2, MAX_PARAMS>, out: &mut [[f64; 2]]) {
        for (k, &i) in self.free.iter().enumerate() {
            let mut c = [full[(0, i)], full[(1, i)]];
            if i == 0
                && let Some(a) = self.aspect
            {
                c[0] += a * full[(0, 1)];
                c[1] += a * full[(1, 1)];
            }
            out[k] = c;
        }
    }

    /// σ of the full parameter vector from σ of the free ones.
    pub(crate) fn expand_sigma(&self, free_sigma: &[f64]) -> Vec<f64> {
        let mut s = vec![0.0; self.base.len()];
        for (k, &i) in self.free.iter().enumerate() {
            s[i] = free_sigma[k];
        }
        if let Some(a) = self.aspect {
            s[1] = a * s[0];
        }
        s
    }
}

/// Projects a board point through `pose` and `cam` with Jacobians w.r.t. the pose
/// (`[rvec, t]`, 2×6) and the full intrinsics.
pub(crate) fn project_point(
    cam: &Camera,
    rvec: &Vector3<f64>,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    obj: &Point3<f64>,
) -> Option<(Point2<f64>, SMatrix<f64, 2, 6>, SMatrix<f64, 2, MAX_PARAMS>)> {
    let pc = r * obj.coords + t;
    let (q, dq_dp, dq_di) = cam.project_with_jacobian(&pc)?;
    let drot = -rotation::skew(&(r * obj.coords)) * rotation::left_jacobian(rvec);
    let mut jp = SMatrix::<f64, 2, 6>::zeros();
    jp.fixed_view_mut::<2, 3>(0, 0).copy_from(&(dq_dp * drot));
    jp.fixed_view_mut::<2, 3>(0, 3).copy_from(&dq_dp);
    Some((q, jp, dq_di))
}

/// Bundle of views sharing one camera: parameters `[free intrinsics, (rvec, t) per view]`.
struct Bundle<'a> {
    views: Vec<&'a View>,
    map: &'a IntrinsicMap,
    m: usize,
}

impl Bundle<'_> {
    fn n(&self) -> usize {
        self.map.len() + 6 * self.views.len()
    }

    /// Calls `f(row, residual, intrinsic jac (free), view index, pose jac)` per point; false
    /// when a point cannot be projected.
    fn visit(
        &self,
        x: &DVector<f64>,
        mut f: impl FnMut(usize, [f64; 2], &[[f64; 2]], usize, &SMatrix<f64, 2, 6>),
    ) -> bool {
        let ni = self.map.len();
        let cam = self.map.camera(&x.as_slice()[..ni]);
        let mut ji = vec![[0.0; 2]; ni];
        let mut row = 0;
        for (v, view) in self.views.iter().enumerate() {
            let o = ni + 6 * v;
            let rvec = Vector3::new(x[o], x[o + 1], x[o + 2]);
            let t = Vector3::new(x[o + 3], x[o + 4], x[o + 5]);
            let r = rotation::exp(&rvec);
            for (obj, img) in view.object.iter().zip(&view.image) {
                let Some((q, jp, di)) = project_point(&cam, &rvec, &r, &t, obj) else {
                    return false;
                };
                self.map.map_jacobian(&di, &mut ji);
                f(row, [q.x - img.x, q.y - img.y], &ji, v, &jp);
                row += 2;
            }
        }
        true
    }
}

impl LmProblem for Bundle<'_> {
    fn num_params(&self) -> usize {
        self.n()
    }
    fn num_residuals(&self) -> usize {
        self.m
    }
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        let ok = self.visit(x, |row, e, _, _, _| {
            out[row] = e[0];
            out[row + 1] = e[1];
        });
        if !ok {
            out.fill(f64::INFINITY);
        }
    }
    fn jacobian(&self, x: &DVector<f64>, j: &mut DMatrix<f64>) {
        let ni = self.map.len();
        self.visit(x, |row, _, ji, v, jp| {
            for (k, c) in ji.iter().enumerate() {
                j[(row, k)] = c[0];
                j[(row + 1, k)] = c[1];
            }
            for k in 0..6 {
                j[(row, ni + 6 * v + k)] = jp[(0, k)];
                j[(row + 1, ni + 6 * v + k)] = jp[(1, k)];
            }
        });
    }
    fn normal_equations(
        &self,
        x: &DVector<f64>,
        jtj: &mut DMatrix<f64>,
        jtr: &mut DVector<f64>,
    ) -> f64 {
        let n = self.n();
        let ni = self.map.len();
        *jtj = DMatrix::zeros(n, n);
        *jtr = DVector::zeros(n);
        let mut cost = 0.0;
        let ok = self.visit(x, |_, e, ji, v, jp| {
            cost += e[0] * e[0] + e[1] * e[1];
            let o = ni + 6 * v;
            // Intrinsics block and its coupling with this view's pose block only.
            for a in 0..ni {
                let ca = ji[a];
                jtr[a] += ca[0] * e[0] + ca[1] * e[1];
                for b in 0..=a {
                    jtj[(a, b)] += ca[0] * ji[b][0] + ca[1] * ji[b][1];
                }
                for b in 0..6 {
                    jtj[(o + b, a)] += jp[(0, b)] * ca[0] + jp[(1, b)] * ca[1];
                }
            }
            for a in 0..6 {
                jtr[o + a] += jp[(0, a)] * e[0] + jp[(1, a)] * e[1];
                for b in 0..=a {
                    jtj[(o + a, o + b)] += jp[(0, a)] * jp[(0, b)] + jp[(1, a)] * jp[(1, b)];
                }
            }
        });
        if !ok {
            return f64::INFINITY;
        }
        // Mirror the lower triangle.
        for a in 0..n {
            for b in 0..a {
                jtj[(b, a)] = jtj[(a, b)];
            }
        }
        cost
    }
}

/// Sum of squared reprojection errors of one view (`None` if a point does not project).
pub(crate) fn view_sse(cam: &Camera, pose: &Pose, view: &View) -> Option<f64> {
    let mut s = 0.0;
    for (o, i) in view.object.iter().zip(&view.image) {
        let q = cam.project(&pose.transform(&o.coords))?;
        s += (q - i).norm_squared();
    }
    Some(s)
}

fn check_view(k: usize, v: &View) -> Result<(), CalibError> {
    if v.object.len() != v.image.len() {
        return Err(CalibError::Mismatch {
            what: "view object/image point counts",
            a: v.object.len().to_string(),
            b: format!("{} (view {k})", v.image.len()),
        });
    }
    if v.object.len() < 4 {
        return Err(CalibError::TooFew {
            what: "points in a view",
            needed: 4,
            got: v.object.len(),
        });
    }
    if v.object.iter().any(|p| p.z.abs() > 1e-9) {
        return Err(CalibError::InvalidParam {
            name: "object points",
            got: format!("view {k} has z != 0"),
            expected: "a planar target with z = 0",
        });
    }
    if v.image
        .iter()
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(CalibError::InvalidParam {
            name: "image points",
            got: format!("view {k} has non-finite values"),
            expected: "finite pixels",
        });
    }
    Ok(())
}

/// The pose of a planar target seen by a known camera (OpenCV `solvePnP` for planar targets:
/// homography initialisation, then Levenberg–Marquardt on reprojection error).
pub fn planar_pose(cam: &Camera, view: &View) -> Result<Pose, CalibError> {
    check_view(0, view)?;
    let mut src = Vec::with_capacity(view.object.len());
    let mut dst = Vec::with_capacity(view.object.len());
    for (o, i) in view.object.iter().zip(&view.image) {
        let n = cam.undistort_point(i).map_err(|e| CalibError::Failed {
            what: "planar pose",
            reason: format!("undistorting {i}: no convergence ({} px)", e.residual_px),
        })?;
        src.push(Point2::new(o.x, o.y));
        dst.push(n);
    }
    let h = homography::dlt(&src, &dst)?;
    let init = pose_from_normalized_homography(&h).ok_or_else(|| CalibError::Failed {
        what: "planar pose",
        reason: "homography does not decompose into a pose".into(),
    })?;
    let map = IntrinsicMap::fixed(cam);
    let b = Bundle {
        views: vec![view],
        map: &map,
        m: 2 * view.object.len(),
    };
    let x0 = DVector::from_iterator(
        6,
        init.rvec().iter().chain(init.translation.iter()).copied(),
    );
    let r = levenberg_marquardt(&b, x0, &LmParams::default())?;
    Ok(Pose::from_rvec_t(
        &Vector3::new(r.x[0], r.x[1], r.x[2]),
        Vector3::new(r.x[3], r.x[4], r.x[5]),
    ))
}

/// `[r1 r2 t] ∝ H` for a homography from the board plane to normalised image coordinates.
fn pose_from_normalized_homography(h: &Matrix3<f64>) -> Option<Pose> {
    let h1 = h.column(0).into_owned();
    let h2 = h.column(1).into_owned();
    let h3 = h.column(2).into_owned();
    let n = 0.5 * (h1.norm() + h2.norm());
    if n <= 0.0 || !n.is_finite() {
        return None;
    }
    let mut lambda = 1.0 / n;
    if h3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let r = rotation::nearest_rotation(&m)?;
    Some(Pose::new(r, h3 * lambda))
}

/// OpenCV's `initIntrinsicParams2D`: focal lengths from homographies with the principal point
/// at `(cx, cy)`.
fn init_focal(hs: &[Matrix3<f64>], cx: f64, cy: f64) -> Option<(f64, f64)> {
    let mut a = DMatrix::<f64>::zeros(2 * hs.len(), 2);
    let mut b = DVector::<f64>::zeros(2 * hs.len());
    let t_inv = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    for (i, h) in hs.iter().enumerate() {
        let hc = t_inv * h;
        let h1 = hc.column(0).into_owned();
        let h2 = hc.column(1).into_owned();
        let d1 = (h1 + h2) * 0.5;
        let d2 = (h1 - h2) * 0.5;
        let (h1, h2, d1, d2) = (
            h1.normalize(),
            h2.normalize(),
            d1.normalize(),
            d2.normalize(),
        );
        a[(2 * i, 0)] = h1.x * h2.x;
        a[(2 * i, 1)] = h1.y * h2.y;
        b[2 * i] = -h1.z * h2.z;
        a[(2 * i + 1, 0)] = d1.x * d2.x;
        a[(2 * i + 1, 1)] = d1.y * d2.y;
        b[2 * i + 1] = -d1.z * d2.z;
    }
    let f = a.svd(true, true).solve(&b, 1e-15).ok()?;
    let fx = (1.0 / f[0].abs()).sqrt();
    let fy = (1.0 / f[1].abs()).sqrt();
    (fx.is_finite() && fy.is_finite()).then_some((fx, fy))
}

/// Calibrates one camera from ≥ 3 views of a planar target (OpenCV `calibrateCameraExtended`).
///
/// `guess` is used only with `use_intrinsic_guess` (and then required); its model must equal
/// `params.model`. Errors: invalid params, too few views or points, non-planar targets, or a
/// failed estimate.
pub fn calibrate_mono(
    views: &[View],
    image_size: Size,
    params: &MonoCalibParams,
    guess: Option<&Camera>,
) -> Result<MonoCalibration, CalibError> {
    params.validate()?;
    for (k, v) in views.iter().enumerate() {
        check_view(k, v)?;
    }
    let first = calibrate_subset(
        views,
        &(0..views.len()).collect::<Vec<_>>(),
        image_size,
        params,
        guess,
    )?;
    let outliers = outlier_views(&first.per_view_rms_px, params.outlier_factor);
    if !params.reject_outliers || outliers.is_empty() {
        return Ok(MonoCalibration { outliers, ..first });
    }
    let keep: Vec<usize> = (0..views.len()).filter(|k| !outliers.contains(k)).collect();
    let second = calibrate_subset(views, &keep, image_size, params, guess)?;
    Ok(MonoCalibration {
        outliers: outliers.clone(),
        rejected: outliers,
        ..second
    })
}

/// Views whose RMS exceeds `factor × median`.
pub fn outlier_views(per_view_rms: &[f64], factor: f64) -> Vec<usize> {
    let mut s: Vec<f64> = per_view_rms
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    if s.len() < 3 {
        return Vec::new();
    }
    s.sort_by(f64::total_cmp);
    let med = s[s.len() / 2];
    per_view_rms
        .iter()
        .enumerate()
        .filter(|(_, v)| !v.is_finite() || **v > factor * med)
        .map(|(k, _)| k)
        .collect()
}

fn calibrate_subset(
    all: &[View],
    used: &[usize],
    size: Size,
    params: &MonoCalibParams,
    guess: Option<&Camera>,
) -> Result<MonoCalibration, CalibError> {
    if used.len() < 3 {
        return Err(CalibError::TooFew {
            what: "calibration views",
            needed: 3,
            got: used.len(),
        });
    }
    let views: Vec<&View> = used.iter().map(|&k| &all[k]).collect();
    let init = if params.use_intrinsic_guess {
        let g = guess.ok_or(CalibError::InvalidParam {
            name: "use_intrinsic_guess",
            got: "true without a camera".into(),
            expected: "an initial camera",
        })?;
        g.validate()?;
        if g.model != params.model {
            return Err(CalibError::Mismatch {
                what: "guess model vs params.model",
                a: format!("{:?}", g.model),
                b: format!("{:?}", params.model),
            });
        }
        *g
    } else {
        let (cx, cy) = (
            (size.width as f64 - 1.0) * 0.5,
            (size.height as f64 - 1.0) * 0.5,
        );
        let mut hs = Vec::with_capacity(views.len());
        for v in &views {
            let src: Vec<_> = v.object.iter().map(|p| Point2::new(p.x, p.y)).collect();
            hs.push(homography::dlt(&src, &v.image)?);
        }
        let (mut fx, mut fy) = init_focal(&hs, cx, cy).ok_or_else(|| CalibError::Failed {
            what: "closed-form intrinsics",
            reason: "views do not constrain the focal length (all boards parallel to the image?)"
                .into(),
        })?;
        if params.fix_aspect_ratio {
            let ratio = guess.map_or(1.0, |g| g.fy / g.fx);
            fx = 0.5 * (fx + fy / ratio);
            fy = fx * ratio;
        }
        let mut c = Camera::pinhole(fx, fy, cx, cy);
        c.model = params.model;
        c
    };
    let map = IntrinsicMap::new(&init, params);
    let mut x = map.initial();
    for v in &views {
        let pose = planar_pose(&init, v)?;
        x.extend(pose.rvec().iter().chain(pose.translation.iter()));
    }
    let npts: usize = views.iter().map(|v| v.object.len()).sum();
    let bundle = Bundle {
        views: views.clone(),
        map: &map,
        m: 2 * npts,
    };
    let lm = LmParams {
        max_iterations: params.max_iterations,
        ..LmParams::default()
    };
    let rep = levenberg_marquardt(&bundle, DVector::from_vec(x), &lm)?;
    let ni = map.len();
    let camera = map.camera(&rep.x.as_slice()[..ni]);
    let n = bundle.n();
    let dof = (2 * npts).saturating_sub(n).max(1) as f64;
    let s2 = rep.final_cost / dof;
    let free_sigma: Vec<f64> = match rep.jtj.clone().try_inverse() {
        Some(inv) => (0..ni)
            .map(|i| (s2 * inv[(i, i)]).max(0.0).sqrt())
            .collect(),
        None => vec![f64::NAN; ni],
    };
    let mut poses = vec![None; all.len()];
    let mut per_view = vec![f64::NAN; all.len()];
    for (k, &vi) in used.iter().enumerate() {
        let o = ni + 6 * k;
        let p = Pose::from_rvec_t(
            &Vector3::new(rep.x[o], rep.x[o + 1], rep.x[o + 2]),
            Vector3::new(rep.x[o + 3], rep.x[o + 4], rep.x[o + 5]),
        );
        per_view[vi] = view_sse(&camera, &p, &all[vi])
            .map_or(f64::INFINITY, |s| (s / all[vi].object.len() as f64).sqrt());
        poses[vi] = Some(p);
    }
    for (vi, pv) in per_view.iter_mut().enumerate() {
        if poses[vi].is_none() {
            *pv = planar_pose(&camera, &all[vi])
                .ok()
                .and_then(|p| view_sse(&camera, &p, &all[vi]))
                .map_or(f64::INFINITY, |s| (s / all[vi].object.len() as f64).sqrt());
        }
    }
    Ok(MonoCalibration {
        camera,
        camera_from_board: poses,
        rms_px: (rep.final_cost / npts as f64).sqrt(),
        per_view_rms_px: per_view,
        sigma: map.expand_sigma(&free_sigma),
        outliers: Vec::new(),
        rejected: Vec::new(),
        iterations: rep.iterations,
    })
}
