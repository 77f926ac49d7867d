//! Perspective-n-point: the pose `cam_from_world` of a calibrated pinhole camera from known
//! 3-D points and their images.
//!
//! - [`p3p`]: the minimal solver (Grunert 1841 in the formulation of Haralick et al. 1994,
//!   our own elimination to a quartic in the distance ratio `v = s₃/s₁`): up to four poses
//!   from three points.
//! - [`epnp`]: EPnP (Lepetit, Moreno-Noguer & Fua 2009) for n ≥ 4 points, with four control
//!   points for a general scene and three for a planar one, the N = 1, 2, 3 linearisations
//!   and Gauss–Newton on the control-point distances.
//! - [`refine_pnp`]: Levenberg–Marquardt ([`crate::lm`]) on the reprojection error in pixels
//!   over the Rodrigues vector and the translation (OpenCV `solvePnPRefineLM`).
//! - [`solve_pnp`] (EPnP + LM) and [`solve_pnp_ransac`] (P3P inside [`Consensus`], EPnP + LM
//!   on the inliers; OpenCV `solvePnPRansac`).
//!
//! Image points passed with a camera matrix `k` are pixels; the `p3p` / `epnp` cores take
//! normalised coordinates `K⁻¹·(u, v, 1)`. There is no lens distortion here: undistort first.
//!
//! ```
//! use nalgebra::{Matrix3, Point2, Point3, Vector3};
//! use stereotype_geom::pnp::solve_pnp;
//! use stereotype_geom::Pose;
//!
//! let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
//! let cam_from_world = Pose::from_rvec_t(&Vector3::new(0.1, -0.2, 0.05), Vector3::new(10.0, -5.0, 500.0));
//! let world: Vec<Point3<f64>> = (0..12)
//!     .map(|i| Point3::new((i % 4) as f64 * 40.0, (i / 4) as f64 * 30.0, ((i * 7) % 5) as f64 * 10.0))
//!     .collect();
//! let image: Vec<Point2<f64>> = world
//!     .iter()
//!     .map(|p| {
//!         let q = k * cam_from_world.transform(&p.coords);
//!         Point2::new(q.x / q.z, q.y / q.z)
//!     })
//!     .collect();
//! let pose = solve_pnp(&world, &image, &k).unwrap();
//! assert!((pose.translation - cam_from_world.translation).norm() < 1e-6);
//! ```

// `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{DMatrix, DVector, Matrix3, Point2, Point3, SMatrix, Vector3};
use rand::Rng;

use crate::GeomError;
use crate::essential::invert_camera_matrix;
use crate::lm::{LmParams, LmProblem, levenberg_marquardt};
use crate::pose::Pose;
use crate::ransac::{Consensus, Estimator, Model, RansacParams};
use crate::rigid::align;
use crate::rotation;

/// A 3-D point (world frame, millimetres) and its image (pixels).
pub type PnpCorrespondence = (Point3<f64>, Point2<f64>);

/// Real roots of `Σ c[i]·xⁱ` (ascending coefficients, degree ≤ 4 after trimming), from the
/// eigenvalues of the companion matrix, each polished by Newton steps. Complex pairs whose
/// imaginary part is below `1e-6·(1 + |re|)` count as (double) real roots: noise turns a
/// double root into such a pair.
fn real_roots(c: &[f64]) -> Vec<f64> {
    let scale = c.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return Vec::new();
    }
    let mut deg = c.len() - 1;
    while deg > 0 && c[deg].abs() <= 1e-14 * scale {
        deg -= 1;
    }
    match deg {
        0 => Vec::new(),
        1 => vec![-c[0] / c[1]],
        _ => {
            let mut m = DMatrix::<f64>::zeros(deg, deg);
            for i in 1..deg {
                m[(i, i - 1)] = 1.0;
            }
            for i in 0..deg {
                m[(i, deg - 1)] = -c[i] / c[deg];
            }
            let ev = m.complex_eigenvalues();
            let eval = |x: f64| {
                let (mut f, mut df) = (0.0, 0.0);
                for i in (0..=deg).rev() {
                    df = df * x + f;
                    f = f * x + c[i];
                }
                (f, df)
            };
            let mut out = Vec::with_capacity(deg);
            for z in ev.iter() {
                if z.im.abs() > 1e-6 * (1.0 + z.re.abs()) {
                    continue;
                }
                let mut x = z.re;
                for _ in 0..3 {
                    let (f, df) = eval(x);
                    if df == 0.0 || !f.is_finite() {
                        break;
                    }
                    let nx = x - f / df;
                    if !nx.is_finite() {
                        break;
                    }
                    x = nx;
                }
                if x.is_finite() {
                    out.push(x);
                }
            }
            out
        }
    }
}

fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn poly_add(acc: &mut Vec<f64>, p: &[f64], s: f64) {
    if acc.len() < p.len() {
        acc.resize(p.len(), 0.0);
    }
    for (a, b) in acc.iter_mut().zip(p) {
        *a += s * b;
    }
}

/// An orthonormal frame with origin `a`, first axis along `b − a`, third normal to the plane
/// of the three points. `None` for (nearly) collinear points.
fn triangle_frame(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let e1 = (b - a).try_normalize(1e-300)?;
    let n = e1.cross(&(c - a));
    let e3 = n.try_normalize(1e-12 * (c - a).norm().max(1e-300))?;
    let e2 = e3.cross(&e1);
    Some(Matrix3::from_columns(&[e1, e2, e3]))
}

/// Every `cam_from_world` (up to four) that maps the three `world` points onto the rays of the
/// three normalised image points `image` in front of the camera.
///
/// Collinear or coincident world points, parallel rays and non-finite input give no solution.
///
/// Derivation: with unit bearings `fᵢ`, unknown distances `sᵢ`, `cos α = f₂·f₃`,
/// `cos β = f₁·f₃`, `cos γ = f₁·f₂` and the world side lengths `a = |P₂P₃|`, `b = |P₁P₃|`,
/// `c = |P₁P₂|`, the law of cosines with `u = s₂/s₁`, `v = s₃/s₁` gives
/// `b²(1 + u² − 2u cos γ) = c²·g(v)` and `b²(u² + v² − 2uv cos α) = a²·g(v)`,
/// `g(v) = 1 + v² − 2v cos β`. Their difference is linear in `u`:
/// `u = N(v)/D(v)`, `N = 1 − v² + K·g(v)`, `K = (a² − c²)/b²`, `D = 2(cos γ − v cos α)`;
/// substituting into the first gives the quartic `N² − 2 cos γ·N·D + (1 − c²/b²·g)·D² = 0`.
#[must_use]
pub fn p3p(world: &[Point3<f64>; 3], image: &[Point2<f64>; 3]) -> Vec<Pose> {
    let mut out = Vec::new();
    if world
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
        || image.iter().any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return out;
    }
    let f: [Vector3<f64>; 3] =
        std::array::from_fn(|i| Vector3::new(image[i].x, image[i].y, 1.0).normalize());
    let (p1, p2, p3) = (world[0].coords, world[1].coords, world[2].coords);
    let Some(frame_w) = triangle_frame(&p1, &p2, &p3) else {
        return out;
    };
    let a2 = (p2 - p3).norm_squared();
    let b2 = (p1 - p3).norm_squared();
    let c2 = (p1 - p2).norm_squared();
    let (ca, cb, cg) = (f[1].dot(&f[2]), f[0].dot(&f[2]), f[0].dot(&f[1]));
    let k = (a2 - c2) / b2;
    let g = [1.0, -2.0 * cb, 1.0];
    // N(v) = (1 + K) − 2K cos β·v + (K − 1)·v².
    let n = [1.0 + k, -2.0 * k * cb, k - 1.0];
    let d = [2.0 * cg, -2.0 * ca];
    let mut q = poly_mul(&n, &n);
    poly_add(&mut q, &poly_mul(&n, &d), -2.0 * cg);
    let mut h = g.map(|x| -(c2 / b2) * x);
    h[0] += 1.0;
    poly_add(&mut q, &poly_mul(&h, &poly_mul(&d, &d)), 1.0);
    for v in real_roots(&q) {
        if !(v > 0.0) {
            continue;
        }
        let dv = d[0] + d[1] * v;
        if dv.abs() < 1e-14 {
            continue;
        }
        let u = (n[0] + n[1] * v + n[2] * v * v) / dv;
        if !(u > 0.0) {
            continue;
        }
        let den = 1.0 + u * u - 2.0 * u * cg;
        if !(den > 0.0) {
            continue;
        }
        let s1 = (c2 / den).sqrt();
        let Some(s) = polish_distances([s1, u * s1, v * s1], [ca, cb, cg], [a2, b2, c2]) else {
            continue;
        };
        let c = [f[0] * s[0], f[1] * s[1], f[2] * s[2]];
        let Some(frame_c) = triangle_frame(&c[0], &c[1], &c[2]) else {
            continue;
        };
        let r = frame_c * frame_w.transpose();
        let t = c[0] - r * p1;
        if r.iter().chain(t.iter()).all(|x| x.is_finite()) {
            out.push(Pose::new(r, t));
        }
    }
    out
}

/// Newton steps on the three law-of-cosines equations in the distances `s`; `None` when the
/// residual stays above 1e-6 of the squared side lengths (a spurious root) or a distance is not
/// positive.
fn polish_distances(mut s: [f64; 3], cos: [f64; 3], side2: [f64; 3]) -> Option<[f64; 3]> {
    let [ca, cb, cg] = cos;
    let [a2, b2, c2] = side2;
    let res = |s: &[f64; 3]| {
        Vector3::new(
            s[0] * s[0] + s[1] * s[1] - 2.0 * s[0] * s[1] * cg - c2,
            s[0] * s[0] + s[2] * s[2] - 2.0 * s[0] * s[2] * cb - b2,
            s[1] * s[1] + s[2] * s[2] - 2.0 * s[1] * s[2] * ca - a2,
        )
    };
    let mut r = res(&s);
    for _ in 0..3 {
        let j = Matrix3::new(
            2.0 * (s[0] - s[1] * cg),
            2.0 * (s[1] - s[0] * cg),
            0.0,
            2.0 * (s[0] - s[2] * cb),
            0.0,
            2.0 * (s[2] - s[0] * cb),
            0.0,
            2.0 * (s[1] - s[2] * ca),
            2.0 * (s[2] - s[1] * ca),
        );
        let Some(ji) = j.try_inverse() else {
            break;
        };
        let d = ji * r;
        let cand = [s[0] - d.x, s[1] - d.y, s[2] - d.z];
        let rc = res(&cand);
        if !(rc.norm() < r.norm()) {
            break;
        }
        s = cand;
        r = rc;
    }
    let scale = a2.max(b2).max(c2);
    (r.amax() <= 1e-6 * scale && s.iter().all(|&x| x > 0.0 && x.is_finite())).then_some(s)
}

fn check(
    what: &'static str,
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    needed: usize,
) -> Result<(), GeomError> {
    if world.len() != image.len() {
        return Err(GeomError::LengthMismatch {
            what,
            a: world.len(),
            b: image.len(),
        });
    }
    if world.len() < needed {
        return Err(GeomError::TooFewPoints {
            what,
            needed,
            got: world.len(),
        });
    }
    if world
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
        || image.iter().any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GeomError::NonFinite { what });
    }
    Ok(())
}

/// Mean of squared normalised reprojection errors (∞ for points behind the camera).
fn mean_sq_error(pose: &Pose, world: &[Point3<f64>], image: &[Point2<f64>]) -> f64 {
    let mut s = 0.0;
    for (p, m) in world.iter().zip(image) {
        let q = pose.transform(&p.coords);
        if q.z <= 0.0 {
            return f64::INFINITY;
        }
        s += (q.x / q.z - m.x).powi(2) + (q.y / q.z - m.y).powi(2);
    }
    s / world.len() as f64
}

/// EPnP pose `cam_from_world` from n ≥ 4 points and their normalised images. Planar scenes
/// (the smallest principal extent below 1e-6 of the largest) use three control points.
///
/// # Errors
/// Fewer than 4 points, unequal lengths, non-finite values, or [`GeomError::Degenerate`] for
/// collinear or coincident world points or a system without a solution in front of the camera.
pub fn epnp(world: &[Point3<f64>], image: &[Point2<f64>]) -> Result<Pose, GeomError> {
    const WHAT: &str = "epnp";
    check(WHAT, world, image, 4)?;
    let deg = |r: &str| GeomError::Degenerate {
        what: WHAT,
        reason: r.into(),
    };
    let n = world.len();
    let c0 = world.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
    let mut cov = Matrix3::zeros();
    for p in world {
        let d = p.coords - c0;
        cov += d * d.transpose();
    }
    cov /= n as f64;
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let lam: [f64; 3] = order.map(|i| eig.eigenvalues[i]);
    let axes: [Vector3<f64>; 3] = order.map(|i| eig.eigenvectors.column(i).into_owned());
    if !(lam[0] > 0.0) || lam[1] <= 1e-10 * lam[0] {
        return Err(deg("world points are collinear or coincide"));
    }
    let planar = lam[2] <= 1e-12 * lam[0];
    let nc = if planar { 3 } else { 4 };
    // Control points: the centroid and the principal axes scaled by their standard deviation.
    let mut ctrl = vec![c0];
    for k in 0..nc - 1 {
        ctrl.push(c0 + axes[k] * lam[k].sqrt());
    }
    // Barycentric coordinates.
    let alphas: Vec<[f64; 4]> = world
        .iter()
        .map(|p| {
            let d = p.coords - c0;
            let mut a = [0.0; 4];
            let mut sum = 0.0;
            for k in 0..nc - 1 {
                a[k + 1] = d.dot(&axes[k]) / lam[k].sqrt();
                sum += a[k + 1];
            }
            a[0] = 1.0 - sum;
            a
        })
        .collect();
    // MᵀM accumulated row by row (3nc unknowns).
    let dim = 3 * nc;
    let mut mtm = DMatrix::<f64>::zeros(dim, dim);
    let mut row = vec![0.0; dim];
    for (a, m) in alphas.iter().zip(image) {
        for (axis, coord) in [(0usize, m.x), (1usize, m.y)] {
            row.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..nc {
                row[3 * j + axis] = a[j];
                row[3 * j + 2] = -a[j] * coord;
            }
            for i in 0..dim {
                if row[i] != 0.0 {
                    for j in 0..dim {
                        mtm[(i, j)] += row[i] * row[j];
                    }
                }
            }
        }
    }
    let eig = mtm.symmetric_eigen();
    let mut ord: Vec<usize> = (0..dim).collect();
    ord.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let nv = if planar { 3 } else { 4 };
    // v[k][j]: the 3-vector of control point j in null vector k.
    let v: Vec<Vec<Vector3<f64>>> = (0..nv)
        .map(|k| {
            let col = eig.eigenvectors.column(ord[k]);
            (0..nc)
                .map(|j| Vector3::new(col[3 * j], col[3 * j + 1], col[3 * j + 2]))
                .collect()
        })
        .collect();
    // Distance constraints between control-point pairs.
    let mut pairs = Vec::new();
    for a in 0..nc {
        for b in a + 1..nc {
            pairs.push((a, b, (ctrl[a] - ctrl[b]).norm_squared()));
        }
    }
    let diff = |k: usize, a: usize, b: usize| v[k][a] - v[k][b];
    let mut inits: Vec<Vec<f64>> = Vec::new();
    // N = 1: β = Σ‖d‖·ρ / Σ‖d‖².
    {
        let (mut num, mut den) = (0.0, 0.0);
        for &(a, b, d2) in &pairs {
            let dn = diff(0, a, b).norm();
            num += dn * d2.sqrt();
            den += dn * dn;
        }
        if den > 0.0 {
            let mut be = vec![0.0; nv];
            be[0] = num / den;
            inits.push(be);
        }
    }
    // N = 2, 3: linear least squares on the products βₖβₗ.
    for nn in 2..=3usize {
        let unknowns = nn * (nn + 1) / 2;
        if unknowns > pairs.len() || nn > nv {
            continue;
        }
        let mut l = DMatrix::<f64>::zeros(pairs.len(), unknowns);
        let mut rho = DVector::<f64>::zeros(pairs.len());
        for (r, &(a, b, d2)) in pairs.iter().enumerate() {
            let mut col = 0;
            for k in 0..nn {
                for m in k..nn {
                    let dk = diff(k, a, b);
                    let dm = diff(m, a, b);
                    l[(r, col)] = if k == m {
                        dk.dot(&dk)
                    } else {
                        2.0 * dk.dot(&dm)
                    };
                    col += 1;
                }
            }
            rho[r] = d2;
        }
        let Ok(sol) = l.svd(true, true).solve(&rho, 1e-12) else {
            continue;
        };
        // β₁ from β₁₁, the others from β₁ₖ.
        let b11 = sol[0];
        let b1 = b11.abs().sqrt();
        if !(b1 > 0.0) {
            continue;
        }
        let mut be = vec![0.0; nv];
        be[0] = b1;
        for k in 1..nn {
            be[k] = sol[k] / b1;
        }
        inits.push(be);
    }
    let mut best: Option<(Pose, f64)> = None;
    for mut be in inits {
        gauss_newton_betas(&mut be, &v, &pairs);
        let mut cam_ctrl: Vec<Vector3<f64>> = (0..nc)
            .map(|j| (0..nv).fold(Vector3::zeros(), |acc, k| acc + v[k][j] * be[k]))
            .collect();
        let cam_pts = |cc: &[Vector3<f64>]| -> Vec<Point3<f64>> {
            alphas
                .iter()
                .map(|a| Point3::from((0..nc).fold(Vector3::zeros(), |acc, j| acc + cc[j] * a[j])))
                .collect()
        };
        let mut pts = cam_pts(&cam_ctrl);
        if pts.iter().map(|p| p.z).sum::<f64>() < 0.0 {
            cam_ctrl.iter_mut().for_each(|c| *c = -*c);
            pts = cam_pts(&cam_ctrl);
        }
        let sim = match align(world, &pts, false) {
            Ok(s) => s,
            Err(e) => {
                let _ = e;
                continue;
            }
        };
        let pose = sim.dst_from_src;
        let err = mean_sq_error(&pose, world, image);
        if err.is_finite() && best.as_ref().is_none_or(|b| err < b.1) {
            best = Some((pose, err));
        }
    }
    best.map(|b| b.0)
        .ok_or_else(|| deg("no EPnP solution in front of the camera"))
}

/// Levenberg–Marquardt on `‖Σₖ βₖ (vₖᵃ − vₖᵇ)‖² = ρ_ab` (damped Gauss–Newton, ≤ 30 steps).
fn gauss_newton_betas(be: &mut [f64], v: &[Vec<Vector3<f64>>], pairs: &[(usize, usize, f64)]) {
    let nv = be.len();
    let eval = |be: &[f64], want_j: bool| -> (f64, DMatrix<f64>, DVector<f64>) {
        let mut jtj = DMatrix::<f64>::zeros(nv, nv);
        let mut jtr = DVector::<f64>::zeros(nv);
        let mut cost = 0.0;
        for &(a, b, d2) in pairs {
            let s = (0..nv).fold(Vector3::zeros(), |acc, k| acc + (v[k][a] - v[k][b]) * be[k]);
            let r = s.norm_squared() - d2;
            cost += r * r;
            if want_j {
                let j: Vec<f64> = (0..nv).map(|k| 2.0 * s.dot(&(v[k][a] - v[k][b]))).collect();
                for p in 0..nv {
                    jtr[p] += j[p] * r;
                    for q in 0..nv {
                        jtj[(p, q)] += j[p] * j[q];
                    }
                }
            }
        }
        (cost, jtj, jtr)
    };
    let (mut cost, mut jtj, mut jtr) = eval(be, true);
    let mut mu = 1e-6 * (0..nv).fold(0.0f64, |a, i| a.max(jtj[(i, i)])).max(1e-300);
    let mut accepted = 0;
    for _ in 0..30 {
        let mut a = jtj.clone();
        for p in 0..nv {
            a[(p, p)] += mu;
        }
        let Some(delta) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
            mu *= 10.0;
            continue;
        };
        let cand: Vec<f64> = be.iter().zip(delta.iter()).map(|(b, d)| b + d).collect();
        let (c, _, _) = eval(&cand, false);
        if c < cost {
            be.copy_from_slice(&cand);
            let rel = (cost - c) / cost.max(1e-300);
            (cost, jtj, jtr) = eval(be, true);
            mu = (mu / 3.0).max(1e-300);
            accepted += 1;
            if rel < 1e-15 || cost == 0.0 || accepted >= 10 {
                return;
            }
        } else {
            mu *= 10.0;
            if !mu.is_finite() {
                return;
            }
        }
    }
}

/// Reprojection residuals in pixels for LM over `x = (rvec, t)`.
struct PnpProblem<'a> {
    world: &'a [Point3<f64>],
    image: &'a [Point2<f64>],
    k: Matrix3<f64>,
}

impl PnpProblem<'_> {
    /// `(R, t, J_l)` of the parameter vector.
    fn unpack(x: &DVector<f64>) -> (Matrix3<f64>, Vector3<f64>, Matrix3<f64>) {
        let r = Vector3::new(x[0], x[1], x[2]);
        (
            rotation::exp(&r),
            Vector3::new(x[3], x[4], x[5]),
            rotation::left_jacobian(&r),
        )
    }

    /// Residual pair of point `i` and, when `jac` is given, its 2 × 6 Jacobian rows.
    fn point(
        &self,
        rot: &Matrix3<f64>,
        t: &Vector3<f64>,
        jl: &Matrix3<f64>,
        i: usize,
        jac: Option<&mut SMatrix<f64, 2, 6>>,
    ) -> (f64, f64) {
        let k = &self.k;
        let q = rot * self.world[i].coords + t;
        let z = q.z.max(MIN_DEPTH);
        let (xn, yn) = (q.x / z, q.y / z);
        let m = &self.image[i];
        let res = (
            k[(0, 0)] * xn + k[(0, 1)] * yn + k[(0, 2)] - m.x,
            k[(1, 1)] * yn + k[(1, 2)] - m.y,
        );
        if let Some(j) = jac {
            // d(u, v)/dq = K₂ₓ₂ · d(xn, yn)/dq; dq/dr = −[R p]× J_l(r); dq/dt = I.
            let dn = SMatrix::<f64, 2, 3>::new(1.0 / z, 0.0, -xn / z, 0.0, 1.0 / z, -yn / z);
            let kk = nalgebra::Matrix2::new(k[(0, 0)], k[(0, 1)], 0.0, k[(1, 1)]);
            let d = kk * dn;
            let dq = -rotation::skew(&(rot * self.world[i].coords)) * jl;
            j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(d * dq));
            j.fixed_view_mut::<2, 3>(0, 3).copy_from(&d);
        }
        res
    }
}

/// Smallest depth used in the projection (points at or behind the camera are clamped so the
/// residuals stay finite; LM then rejects steps that move points there).
const MIN_DEPTH: f64 = 1e-9;

impl LmProblem for PnpProblem<'_> {
    fn num_params(&self) -> usize {
        6
    }
    fn num_residuals(&self) -> usize {
        2 * self.world.len()
    }
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        let (rot, t, jl) = Self::unpack(x);
        for i in 0..self.world.len() {
            let (a, b) = self.point(&rot, &t, &jl, i, None);
            out[2 * i] = a;
            out[2 * i + 1] = b;
        }
    }
    fn jacobian(&self, x: &DVector<f64>, jac: &mut DMatrix<f64>) {
        let (rot, t, jl) = Self::unpack(x);
        let mut j = SMatrix::<f64, 2, 6>::zeros();
        for i in 0..self.world.len() {
            self.point(&rot, &t, &jl, i, Some(&mut j));
            jac.fixed_view_mut::<2, 6>(2 * i, 0).copy_from(&j);
        }
    }
    fn normal_equations(
        &self,
        x: &DVector<f64>,
        jtj: &mut DMatrix<f64>,
        jtr: &mut DVector<f64>,
    ) -> f64 {
        // Accumulated per point: no 2n × 6 Jacobian is formed. Each Jacobian row is
        // `[e·J_l, d]` with `d` the row of `K₂ₓ₂·∂(xn, yn)/∂q` and `e = d·(−[Rp]×) = Rp × d`,
        // so the sums run over the local rows `[e, d]` (upper triangle only) and `J_l` is
        // applied once at the end: `JᵀJ = Tᵀ·(Σ [e d]ᵀ[e d])·T`, `T = diag(J_l, I)`.
        let (rot, t, jl) = Self::unpack(x);
        let k = &self.k;
        let (fx, sk, cx, fy, cy) = (k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]);
        let mut a = [[0.0f64; 6]; 6];
        let mut g = [0.0f64; 6];
        let mut cost = 0.0;
        let add = |row: [f64; 6], r: f64, a: &mut [[f64; 6]; 6], g: &mut [f64; 6]| {
            for i in 0..6 {
                g[i] += row[i] * r;
                for j in i..6 {
                    a[i][j] += row[i] * row[j];
                }
            }
        };
        for (p, m) in self.world.iter().zip(self.image) {
            let rp = rot * p.coords;
            let q = rp + t;
            let z = q.z.max(MIN_DEPTH);
            let iz = 1.0 / z;
            let (xn, yn) = (q.x * iz, q.y * iz);
            let r0 = fx * xn + sk * yn + cx - m.x;
            let r1 = fy * yn + cy - m.y;
            cost += r0 * r0 + r1 * r1;
            let d0 = Vector3::new(fx * iz, sk * iz, -(fx * xn + sk * yn) * iz);
            let d1 = Vector3::new(0.0, fy * iz, -fy * yn * iz);
            let e0 = rp.cross(&d0);
            let e1 = rp.cross(&d1);
            add([e0.x, e0.y, e0.z, d0.x, d0.y, d0.z], r0, &mut a, &mut g);
            add([e1.x, e1.y, e1.z, d1.x, d1.y, d1.z], r1, &mut a, &mut g);
        }
        let mut l = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..6 {
            for j in i..6 {
                l[(i, j)] = a[i][j];
                l[(j, i)] = a[i][j];
            }
        }
        let mut tm = SMatrix::<f64, 6, 6>::identity();
        tm.fixed_view_mut::<3, 3>(0, 0).copy_from(&jl);
        let full = tm.transpose() * l * tm;
        let gv = tm.transpose() * SMatrix::<f64, 6, 1>::from_column_slice(&g);
        *jtj = DMatrix::from_column_slice(6, 6, full.as_slice());
        *jtr = DVector::from_column_slice(gv.as_slice());
        cost
    }
    fn cost(&self, x: &DVector<f64>) -> f64 {
        let (rot, t, jl) = Self::unpack(x);
        (0..self.world.len())
            .map(|i| {
                let (a, b) = self.point(&rot, &t, &jl, i, None);
                a * a + b * b
            })
            .sum()
    }
}

/// Levenberg–Marquardt refinement of `cam_from_world` on the reprojection error in pixels
/// (OpenCV `solvePnPRefineLM`).
///
/// # Errors
/// Fewer than 3 points, unequal lengths, non-finite values, a bad `k`, or a solver failure.
pub fn refine_pnp(
    cam_from_world: &Pose,
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Matrix3<f64>,
    params: &LmParams,
) -> Result<Pose, GeomError> {
    check("refine_pnp", world, image, 3)?;
    invert_camera_matrix(k)?;
    let problem = PnpProblem {
        world,
        image,
        k: *k,
    };
    let r = cam_from_world.rvec();
    let t = cam_from_world.translation;
    let x0 = DVector::from_vec(vec![r.x, r.y, r.z, t.x, t.y, t.z]);
    let rep = levenberg_marquardt(&problem, x0, params)?;
    let x = rep.x;
    let pose = Pose::from_rvec_t(
        &Vector3::new(x[0], x[1], x[2]),
        Vector3::new(x[3], x[4], x[5]),
    );
    if pose
        .rotation
        .iter()
        .chain(pose.translation.iter())
        .all(|v| v.is_finite())
    {
        Ok(pose)
    } else {
        Err(GeomError::SolverFailed {
            what: "refine_pnp",
            reason: "non-finite pose".into(),
        })
    }
}

/// Reprojection error in pixels of one correspondence; ∞ behind the camera.
#[must_use]
pub fn reprojection_error(
    cam_from_world: &Pose,
    k: &Matrix3<f64>,
    world: &Point3<f64>,
    image: &Point2<f64>,
) -> f64 {
    let q = cam_from_world.transform(&world.coords);
    if !(q.z > 0.0) {
        return f64::INFINITY;
    }
    let (xn, yn) = (q.x / q.z, q.y / q.z);
    let u = k[(0, 0)] * xn + k[(0, 1)] * yn + k[(0, 2)];
    let v = k[(1, 1)] * yn + k[(1, 2)];
    let e = (u - image.x).hypot(v - image.y);
    if e.is_nan() { f64::INFINITY } else { e }
}

fn normalize(k_inv: &Matrix3<f64>, p: &Point2<f64>) -> Point2<f64> {
    let v = k_inv * Vector3::new(p.x, p.y, 1.0);
    Point2::new(v.x / v.z, v.y / v.z)
}

/// Fails with [`GeomError::Degenerate`] when the world points are collinear or coincide.
fn check_not_collinear(what: &'static str, world: &[Point3<f64>]) -> Result<(), GeomError> {
    let n = world.len() as f64;
    let c0 = world.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in world {
        let d = p.coords - c0;
        cov += d * d.transpose();
    }
    let mut ev: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    if !(ev[2] > 0.0) || ev[1] <= 1e-10 * ev[2] {
        return Err(GeomError::Degenerate {
            what,
            reason: "world points are collinear or coincide".into(),
        });
    }
    Ok(())
}

/// `cam_from_world` from n ≥ 4 correspondences (pixels, camera `k`): EPnP, then
/// Levenberg–Marquardt on the reprojection error (OpenCV `solvePnP(SOLVEPNP_EPNP)` followed by
/// `solvePnPRefineLM`).
///
/// # Errors
/// Fewer than 4 points, unequal lengths, non-finite values, a bad `k`, or
/// [`GeomError::Degenerate`] for collinear world points.
pub fn solve_pnp(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Matrix3<f64>,
) -> Result<Pose, GeomError> {
    const WHAT: &str = "solve_pnp";
    check(WHAT, world, image, 4)?;
    let k_inv = invert_camera_matrix(k)?;
    check_not_collinear(WHAT, world)?;
    let norm: Vec<Point2<f64>> = image.iter().map(|p| normalize(&k_inv, p)).collect();
    let init = epnp(world, &norm)?;
    refine_pnp(&init, world, image, k, &final_lm())
}

/// LM settings of the final refinement: 20 iterations as OpenCV `solvePnPRefineLM`'s default
/// criteria, tolerances tight enough for exact data to converge to rounding.
fn final_lm() -> LmParams {
    LmParams {
        max_iterations: 20,
        step_tolerance: 1e-12,
        cost_tolerance: 1e-12,
        ..LmParams::default()
    }
}

/// A pose hypothesis with the camera matrix it is scored under.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PnpModel {
    /// The pose.
    pub cam_from_world: Pose,
    /// The camera matrix.
    pub k: Matrix3<f64>,
}

impl Model<PnpCorrespondence> for PnpModel {
    fn residual(&self, d: &PnpCorrespondence) -> f64 {
        reprojection_error(&self.cam_from_world, &self.k, &d.0, &d.1)
    }
    fn residual_sq(&self, d: &PnpCorrespondence) -> f64 {
        let q = self.cam_from_world.transform(&d.0.coords);
        if !(q.z > 0.0) {
            return f64::INFINITY;
        }
        let iz = 1.0 / q.z;
        let (xn, yn) = (q.x * iz, q.y * iz);
        let k = &self.k;
        let u = k[(0, 0)] * xn + k[(0, 1)] * yn + k[(0, 2)] - d.1.x;
        let v = k[(1, 1)] * yn + k[(1, 2)] - d.1.y;
        let e2 = u * u + v * v;
        if e2.is_nan() { f64::INFINITY } else { e2 }
    }
}

/// P3P minimal solver (three points, up to four models); refit: 4 LM steps from the current
/// model (EPnP start if that fails).
#[derive(Clone, Copy, Debug)]
pub struct PnpEstimator {
    k: Matrix3<f64>,
    k_inv: Matrix3<f64>,
}

impl PnpEstimator {
    /// An estimator for camera matrix `k`.
    ///
    /// # Errors
    /// [`GeomError::InvalidParam`] for a bad `k`.
    pub fn new(k: &Matrix3<f64>) -> Result<Self, GeomError> {
        Ok(Self {
            k: *k,
            k_inv: invert_camera_matrix(k)?,
        })
    }
}

impl Estimator<PnpCorrespondence> for PnpEstimator {
    type Model = PnpModel;
    fn min_samples(&self) -> usize {
        3
    }
    fn estimate(&self, s: &[PnpCorrespondence], out: &mut Vec<PnpModel>) {
        if s.len() < 3 {
            return;
        }
        let w = [s[0].0, s[1].0, s[2].0];
        let m = [
            normalize(&self.k_inv, &s[0].1),
            normalize(&self.k_inv, &s[1].1),
            normalize(&self.k_inv, &s[2].1),
        ];
        out.extend(p3p(&w, &m).into_iter().map(|p| PnpModel {
            cam_from_world: p,
            k: self.k,
        }));
    }
    fn refit(&self, inliers: &[PnpCorrespondence], current: &PnpModel) -> Option<PnpModel> {
        if inliers.len() < 6 {
            return None;
        }
        let world: Vec<Point3<f64>> = inliers.iter().map(|d| d.0).collect();
        let image: Vec<Point2<f64>> = inliers.iter().map(|d| d.1).collect();
        let lm = LmParams {
            max_iterations: 4,
            ..LmParams::default()
        };
        // LM from the hypothesis (already close: it has the most support so far); EPnP only
        // when that fails.
        let pose = refine_pnp(&current.cam_from_world, &world, &image, &self.k, &lm)
            .ok()
            .or_else(|| {
                let norm: Vec<Point2<f64>> =
                    image.iter().map(|p| normalize(&self.k_inv, p)).collect();
                let init = epnp(&world, &norm).ok()?;
                refine_pnp(&init, &world, &image, &self.k, &lm).ok()
            })?;
        Some(PnpModel {
            cam_from_world: pose,
            k: self.k,
        })
    }
}

/// Parameters of [`solve_pnp_ransac`] (OpenCV `solvePnPRansac` defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PnpParams {
    /// Consensus settings; `threshold` is the reprojection error in pixels. OpenCV defaults:
    /// `reprojectionError` 8 px, `confidence` 0.99, `iterationsCount` 100. Local
    /// optimisation is off by default (as in OpenCV): the final polish (refit + LM on all
    /// inliers) reaches the same optimum here, and LO per new best model doubled the run time.
    pub ransac: RansacParams,
    /// Levenberg–Marquardt on all final inliers (default on).
    pub refine: bool,
}

impl Default for PnpParams {
    fn default() -> Self {
        Self {
            ransac: RansacParams {
                threshold: 8.0,
                confidence: 0.99,
                max_iterations: 100,
                local_optimisation: false,
                ..RansacParams::default()
            },
            refine: true,
        }
    }
}

impl PnpParams {
    /// Checks every field.
    ///
    /// # Errors
    /// [`GeomError::InvalidParam`].
    pub fn validate(&self) -> Result<(), GeomError> {
        self.ransac.validate()
    }
}

/// The result of [`solve_pnp_ransac`].
#[derive(Clone, Debug, PartialEq)]
pub struct RobustPnp {
    /// The pose.
    pub cam_from_world: Pose,
    /// Indices of the inlier correspondences.
    pub inliers: Vec<usize>,
    /// Consensus iterations run.
    pub iterations: usize,
}

/// Robust `cam_from_world` from putative correspondences (pixels, camera `k`): P3P inside
/// MSAC with local optimisation, then EPnP + LM on the inliers (OpenCV `solvePnPRansac`).
///
/// # Errors
/// Fewer than 4 points, unequal lengths, non-finite values, invalid parameters, collinear
/// world points ([`GeomError::Degenerate`]), or no consensus.
pub fn solve_pnp_ransac<R: Rng>(
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    k: &Matrix3<f64>,
    params: &PnpParams,
    rng: R,
) -> Result<RobustPnp, GeomError> {
    const WHAT: &str = "solve_pnp_ransac";
    check(WHAT, world, image, 4)?;
    params.validate()?;
    let est = PnpEstimator::new(k)?;
    check_not_collinear(WHAT, world)?;
    let data: Vec<PnpCorrespondence> = world.iter().copied().zip(image.iter().copied()).collect();
    let mut c = Consensus::new(params.ransac, rng)?;
    let r = c.run(&est, &data)?;
    let mut pose = r.model.cam_from_world;
    let mut inliers = r.inliers;
    if params.refine && inliers.len() >= 4 {
        let w: Vec<_> = inliers.iter().map(|&i| world[i]).collect();
        let m: Vec<_> = inliers.iter().map(|&i| image[i]).collect();
        if let Ok(p) = refine_pnp(&pose, &w, &m, k, &final_lm()) {
            let t = params.ransac.threshold;
            let new_inl: Vec<usize> = (0..data.len())
                .filter(|&i| reprojection_error(&p, k, &world[i], &image[i]) <= t)
                .collect();
            if new_inl.len() >= inliers.len() {
                pose = p;
                inliers = new_inl;
            }
        }
    }
    Ok(RobustPnp {
        cam_from_world: pose,
        inliers,
        iterations: r.iterations,
    })
}

#[cfg(test)]
mod tests {
    //! Ground truth: seeded synthetic scenes, a camera `k` (f = 800 px, 640 × 480) about 1 m
    //! from a 400 mm object (non-planar box or planar board), random rotation.
    //!
    //! Tolerances: noiseless solutions are exact up to rounding; the P3P quartic roots and the
    //! EPnP eigenvectors are polished (Newton, LM) so 1e-6 mm / 1e-6 rad is conservative by
    //! several orders of magnitude (float error ≈ 1e-13 relative of 1000 mm). With σ = 1 px
    //! noise on ~100 inliers at f = 800 and depth 1000 mm, the expected pose error is
    //! ≈ σ/f·Z/√n ≈ 0.13 mm lateral and ≈ 1 mm in depth (Z/extent ≈ 2.5 amplifies it); the
    //! rotation about axes in the image plane is the worst conditioned (tilt is a second-order
    //! perspective effect, worse for a planar board). Measured over five seeds: 0.5–3e-3 rad
    //! and 0.3–1.5 mm non-planar, 1.5–7e-3 rad and 0.6–2.7 mm planar. The noisy-case bounds
    //! (0.015 rad, 5 mm) are ≈ 2× the worst measured; the real check is that RANSAC returns
    //! the maximum-likelihood pose of the true inliers to 1e-6 rad / 1e-4 mm.
    use super::*;
    use rand::RngExt;

    fn k() -> Matrix3<f64> {
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 810.0, 240.0, 0.0, 0.0, 1.0)
    }

    fn gauss(rng: &mut stereotype_testkit::ChaCha8Rng) -> f64 {
        let u1: f64 = rng.random_range(1e-12..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    struct Scene {
        cam_from_world: Pose,
        world: Vec<Point3<f64>>,
        image: Vec<Point2<f64>>,
        is_inlier: Vec<bool>,
    }

    fn scene(seed: u64, n: usize, sigma: f64, outliers: f64, planar: bool) -> Scene {
        let mut rng = stereotype_testkit::rng(seed);
        let rv = Vector3::new(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-3.0..3.0),
        );
        let rot = rotation::exp(&rv);
        // Object centred 1000 mm in front of the camera.
        let t = Vector3::new(
            rng.random_range(-50.0..50.0),
            rng.random_range(-50.0..50.0),
            1000.0,
        ) - rot * Vector3::new(200.0, 200.0, 0.0);
        let cam_from_world = Pose::new(rot, t);
        let kk = k();
        let (mut world, mut image, mut is_inlier) = (vec![], vec![], vec![]);
        for i in 0..n {
            let z = if planar {
                0.0
            } else {
                rng.random_range(-200.0..200.0)
            };
            let p = Point3::new(
                rng.random_range(0.0..400.0),
                rng.random_range(0.0..400.0),
                z,
            );
            let out = (i as f64) < outliers * n as f64;
            let q = kk * cam_from_world.transform(&p.coords);
            let m = if out {
                Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
            } else {
                Point2::new(
                    q.x / q.z + sigma * gauss(&mut rng),
                    q.y / q.z + sigma * gauss(&mut rng),
                )
            };
            world.push(p);
            image.push(m);
            is_inlier.push(!out);
        }
        Scene {
            cam_from_world,
            world,
            image,
            is_inlier,
        }
    }

    fn errors(a: &Pose, b: &Pose) -> (f64, f64) {
        (
            rotation::log(&(a.rotation.transpose() * b.rotation)).norm(),
            (a.translation - b.translation).norm(),
        )
    }

    #[test]
    fn p3p_is_exact_and_contains_the_truth() {
        let k_inv = invert_camera_matrix(&k()).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for seed in 0..200 {
            let s = scene(seed, 3, 0.0, 0.0, false);
            let w = [s.world[0], s.world[1], s.world[2]];
            let m = [0, 1, 2].map(|i| normalize(&k_inv, &s.image[i]));
            let sols = p3p(&w, &m);
            assert!(
                !sols.is_empty() && sols.len() <= 4,
                "seed {seed}: {}",
                sols.len()
            );
            // Every solution reprojects the three points exactly.
            for p in &sols {
                for i in 0..3 {
                    let e = reprojection_error(p, &k(), &s.world[i], &s.image[i]);
                    assert!(e < 1e-6, "seed {seed}: {e} px");
                }
            }
            let best = sols
                .iter()
                .map(|p| errors(p, &s.cam_from_world))
                .min_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)))
                .unwrap();
            worst = (worst.0.max(best.0), worst.1.max(best.1));
        }
        assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "worst {worst:?}");
    }

    #[test]
    fn epnp_and_solve_pnp_are_exact_on_noiseless_data() -> Result<(), GeomError> {
        let k_inv = invert_camera_matrix(&k())?;
        for planar in [false, true] {
            for (seed, n) in [(5, 100), (4, 20), (3, 6), (2, 5), (1, 4)] {
                let s = scene(seed, n, 0.0, 0.0, planar);
                let norm: Vec<_> = s.image.iter().map(|p| normalize(&k_inv, p)).collect();
                let e = epnp(&s.world, &norm)?;
                let (re, te) = errors(&e, &s.cam_from_world);
                // EPnP alone: exact data make the null space exact up to rounding.
                assert!(
                    re < 1e-6 && te < 1e-3,
                    "epnp planar={planar} n={n}: {re} {te}"
                );
                let p = solve_pnp(&s.world, &s.image, &k())?;
                let (re, te) = errors(&p, &s.cam_from_world);
                assert!(
                    re < 1e-6 && te < 1e-6,
                    "planar={planar} n={n}: {re} rad {te} mm"
                );
            }
        }
        Ok(())
    }

    #[test]
    fn noisy_pnp_with_outliers() -> Result<(), GeomError> {
        for planar in [false, true] {
            for seed in 0..5 {
                let s = scene(40 + seed, 150, 1.0, 0.3, planar);
                let r = solve_pnp_ransac(
                    &s.world,
                    &s.image,
                    &k(),
                    &PnpParams::default(),
                    stereotype_testkit::rng(seed),
                )?;
                // 8 px ≫ 3σ keeps every true inlier; an outlier survives only if it lands
                // within 8 px of its true projection by chance (area ratio ≈ 200/307200).
                let good = r.inliers.iter().filter(|&&i| s.is_inlier[i]).count();
                assert_eq!(good, 105, "planar={planar} seed {seed}");
                assert!(r.inliers.len() - good <= 2);
                // The maximum-likelihood pose on the true inliers (EPnP + LM without outliers).
                let clean: Vec<usize> = (0..150).filter(|&i| s.is_inlier[i]).collect();
                let w: Vec<_> = clean.iter().map(|&i| s.world[i]).collect();
                let m: Vec<_> = clean.iter().map(|&i| s.image[i]).collect();
                let ml = solve_pnp(&w, &m, &k())?;
                let (re, te) = errors(&ml, &s.cam_from_world);
                assert!(
                    re < 0.015 && te < 5.0,
                    "ML planar={planar} seed {seed}: {re} rad {te} mm"
                );
                // RANSAC with the same inliers converges to the same optimum.
                if r.inliers.len() == good {
                    let (re, te) = errors(&r.cam_from_world, &ml);
                    assert!(
                        re < 1e-6 && te < 1e-4,
                        "planar={planar} seed {seed}: {re} {te}"
                    );
                }
                let (re, te) = errors(&r.cam_from_world, &s.cam_from_world);
                assert!(
                    re < 0.015 && te < 5.0,
                    "planar={planar} seed {seed}: {re} rad {te} mm"
                );
            }
        }
        Ok(())
    }

    #[test]
    fn too_few_collinear_and_bad_input_are_errors() {
        let s = scene(9, 10, 0.0, 0.0, false);
        assert!(matches!(
            solve_pnp(&s.world[..3], &s.image[..3], &k()),
            Err(GeomError::TooFewPoints { .. })
        ));
        assert!(matches!(
            solve_pnp_ransac(
                &s.world[..3],
                &s.image[..3],
                &k(),
                &PnpParams::default(),
                stereotype_testkit::rng(0)
            ),
            Err(GeomError::TooFewPoints { .. })
        ));
        let line: Vec<_> = (0..10)
            .map(|i| Point3::new(f64::from(i), 2.0 * f64::from(i), 0.0))
            .collect();
        assert!(matches!(
            solve_pnp(&line, &s.image, &k()),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(matches!(
            solve_pnp_ransac(
                &line,
                &s.image,
                &k(),
                &PnpParams::default(),
                stereotype_testkit::rng(0)
            ),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(matches!(
            epnp(&line, &s.image),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(
            p3p(
                &[line[0], line[1], line[2]],
                &[s.image[0], s.image[1], s.image[2]]
            )
            .is_empty()
        );
        let mut bad = s.image.clone();
        bad[0].x = f64::NAN;
        assert!(matches!(
            solve_pnp(&s.world, &bad, &k()),
            Err(GeomError::NonFinite { .. })
        ));
        assert!(matches!(
            solve_pnp(&s.world, &s.image[..9], &k()),
            Err(GeomError::LengthMismatch { .. })
        ));
        assert!(matches!(
            solve_pnp(&s.world, &s.image, &Matrix3::zeros()),
            Err(GeomError::InvalidParam { .. })
        ));
    }

    #[test]
    fn real_roots_of_known_polynomials() {
        // (x − 1)(x − 2)(x + 3)(x² + 1) has real roots 1, 2, −3 — but degree 5: use the quartic
        // (x − 1)(x − 2)(x + 3)(x − 0.5).
        let p = poly_mul(
            &poly_mul(&[-1.0, 1.0], &[-2.0, 1.0]),
            &poly_mul(&[3.0, 1.0], &[-0.5, 1.0]),
        );
        let mut r = real_roots(&p);
        r.sort_by(f64::total_cmp);
        let want = [-3.0, 0.5, 1.0, 2.0];
        assert_eq!(r.len(), 4);
        for (a, b) in r.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
        // x² + 1: no real roots.
        assert!(real_roots(&[1.0, 0.0, 1.0]).is_empty());
    }
}
