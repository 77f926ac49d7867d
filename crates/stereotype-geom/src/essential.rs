//! The essential matrix `E` of two calibrated views: the five-point minimal solver, a robust
//! estimator (OpenCV `findEssentialMat(RANSAC)`), the four-fold decomposition and the
//! cheirality test (OpenCV `recoverPose`).
//!
//! Conventions (OpenCV's): points are *normalised* image coordinates `x = K⁻¹·(u, v, 1)ᵀ`;
//! `dstᵀ·E·src = 0`; `E = [t]×·R` where `(R, t)` is `dst_from_src` (`x_dst ~ R·X_src + t`),
//! `‖t‖ = 1`.
//!
//! # Five-point solver (Stewénius, Engels & Nistér 2006, "Recent developments on direct
//! relative orientation", the Gröbner-basis / action-matrix form of Nistér 2004)
//!
//! Our own derivation, written down in `docs/algorithms/geom-pnp.md`:
//! 1. the five epipolar constraints `(dst ⊗ src)ᵀ·vec(E) = 0` leave a 4-dimensional null space
//!    `E = x·X + y·Y + z·Z + W` (right singular vectors of the 5 × 9 system);
//! 2. `det E = 0` and the nine trace constraints `2·E·Eᵀ·E − tr(E·Eᵀ)·E = 0` are ten cubics in
//!    `(x, y, z)` over the 20 monomials of degree ≤ 3, ordered with the ten cubic monomials
//!    first;
//! 3. Gauss–Jordan elimination of the 10 × 20 coefficient matrix writes every cubic monomial
//!    as a combination of the basis `b = (x², xy, y², xz, yz, z², x, y, z, 1)`;
//! 4. multiplication by `x` maps `b` into cubic monomials and `b` itself, so `x·b = M·b` with
//!    a 10 × 10 action matrix `M`; its real eigenvalues are the `x` of the (≤ 10) solutions
//!    and the eigenvectors give `y = b₈/b₁₀`, `z = b₉/b₁₀`.
//!
//! ```
//! use nalgebra::{Point2, Vector3};
//! use stereotype_geom::essential::{five_point, recover_pose};
//! use stereotype_geom::Pose;
//!
//! let dst_from_src = Pose::from_rvec_t(&Vector3::new(0.05, -0.1, 0.02), Vector3::new(1.0, 0.1, 0.2));
//! let world = [[0.1, 0.2, 4.0], [-0.5, 0.3, 5.0], [0.4, -0.4, 6.0], [0.0, 0.0, 3.5], [-0.3, -0.6, 4.5]];
//! let (mut src, mut dst) = (vec![], vec![]);
//! for p in world {
//!     let p = Vector3::from(p);
//!     let q = dst_from_src.transform(&p);
//!     src.push(Point2::new(p.x / p.z, p.y / p.z));
//!     dst.push(Point2::new(q.x / q.z, q.y / q.z));
//! }
//! let candidates = five_point(&src, &dst).unwrap();
//! let best = candidates
//!     .iter()
//!     .filter_map(|e| recover_pose(e, &src, &dst, 50.0).ok())
//!     .max_by_key(|r| r.inliers.len())
//!     .unwrap();
//! assert!((best.dst_from_src.rotation - dst_from_src.rotation).norm() < 1e-8);
//! ```

// `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{DMatrix, DVector, Matrix3, Point2, SMatrix, Vector3};
use rand::Rng;

use crate::GeomError;
use crate::fundamental::sampson_distance;
use crate::lm::{LmParams, LmProblem, levenberg_marquardt};
use crate::pose::Pose;
use crate::ransac::{Consensus, Estimator, Model, RansacParams};
use crate::robust_homography::Correspondence;

/// Exponents `(x, y, z)` of the 20 monomials of degree ≤ 3: the ten cubics first, then the
/// action-matrix basis `x², xy, y², xz, yz, z², x, y, z, 1`.
const MONOMIALS: [(u8, u8, u8); 20] = [
    (3, 0, 0),
    (2, 1, 0),
    (1, 2, 0),
    (0, 3, 0),
    (2, 0, 1),
    (1, 1, 1),
    (0, 2, 1),
    (1, 0, 2),
    (0, 1, 2),
    (0, 0, 3),
    (2, 0, 0),
    (1, 1, 0),
    (0, 2, 0),
    (1, 0, 1),
    (0, 1, 1),
    (0, 0, 2),
    (1, 0, 0),
    (0, 1, 0),
    (0, 0, 1),
    (0, 0, 0),
];

/// Index of monomial `x^a y^b z^c` in [`MONOMIALS`] (`a + b + c ≤ 3`).
const fn mono_index(a: u8, b: u8, c: u8) -> usize {
    let mut i = 0;
    while i < 20 {
        let m = MONOMIALS[i];
        if m.0 == a && m.1 == b && m.2 == c {
            return i;
        }
        i += 1;
    }
    usize::MAX
}

/// For every monomial of degree ≤ 2 (index 10..20), the indices of its products with
/// `x`, `y`, `z`, `1`.
const MUL_TABLE: [[usize; 4]; 10] = {
    let mut t = [[0usize; 4]; 10];
    let mut k = 0;
    while k < 10 {
        let (a, b, c) = MONOMIALS[10 + k];
        t[k] = [
            mono_index(a + 1, b, c),
            mono_index(a, b + 1, c),
            mono_index(a, b, c + 1),
            10 + k,
        ];
        k += 1;
    }
    t
};

/// A polynomial of degree ≤ 3 in `(x, y, z)` over [`MONOMIALS`].
type Poly = [f64; 20];
/// A linear polynomial `l₀x + l₁y + l₂z + l₃`.
type Lin = [f64; 4];

/// `p · l` for `deg p ≤ 2`.
fn mul_lin(p: &Poly, l: &Lin) -> Poly {
    let mut out = [0.0; 20];
    for k in 0..10 {
        let c = p[10 + k];
        if c != 0.0 {
            for (j, &idx) in MUL_TABLE[k].iter().enumerate() {
                out[idx] += c * l[j];
            }
        }
    }
    out
}

fn lin_poly(l: &Lin) -> Poly {
    let mut p = [0.0; 20];
    p[16] = l[0];
    p[17] = l[1];
    p[18] = l[2];
    p[19] = l[3];
    p
}

fn add_scaled(acc: &mut Poly, p: &Poly, s: f64) {
    for (a, b) in acc.iter_mut().zip(p) {
        *a += s * b;
    }
}

fn check(
    what: &'static str,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    needed: usize,
) -> Result<(), GeomError> {
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what,
            a: src.len(),
            b: dst.len(),
        });
    }
    if src.len() < needed {
        return Err(GeomError::TooFewPoints {
            what,
            needed,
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

/// Every essential matrix (up to 10, each `‖E‖_F = 1`) through five correspondences in
/// normalised coordinates. With more than five points the four-dimensional null space is the
/// least-squares one (the four smallest singular vectors).
///
/// # Errors
/// Fewer than 5 points, unequal lengths, non-finite values, or [`GeomError::Degenerate`] when
/// the elimination template is singular (coincident points, a critical configuration).
pub fn five_point(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<Vec<Matrix3<f64>>, GeomError> {
    const WHAT: &str = "essential five_point";
    check(WHAT, src, dst, 5)?;
    let deg = |r: &str| GeomError::Degenerate {
        what: WHAT,
        reason: r.into(),
    };
    // 1. Null space of the epipolar constraints (rows padded to 9 for a full V).
    let rows = src.len().max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let (s, d) = ([s.x, s.y, 1.0], [d.x, d.y, 1.0]);
        for r in 0..3 {
            for c in 0..3 {
                a[(i, 3 * r + c)] = d[r] * s[c];
            }
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.ok_or_else(|| deg("SVD failed"))?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| sv[i].total_cmp(&sv[j]));
    // The constraint matrix must have rank 5: a fifth tiny singular value means repeated or
    // otherwise dependent points.
    if sv[order[4]] <= 1e-10 * sv[order[8]].max(1e-300) {
        return Err(deg("epipolar constraints have rank < 5 (repeated points?)"));
    }
    let basis: [[f64; 9]; 4] = std::array::from_fn(|k| std::array::from_fn(|j| vt[(order[k], j)]));
    // E_ij as a linear polynomial in (x, y, z): x·X + y·Y + z·Z + W, X..W = basis[0..4].
    let e: [[Lin; 3]; 3] = std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            let j = 3 * r + c;
            [basis[0][j], basis[1][j], basis[2][j], basis[3][j]]
        })
    });
    // 2. Ten cubic constraints.
    let mut eet = [[[0.0; 20]; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            let mut p = [0.0; 20];
            for (a, b) in e[i].iter().zip(&e[j]) {
                add_scaled(&mut p, &mul_lin(&lin_poly(a), b), 1.0);
            }
            eet[i][j] = p;
            eet[j][i] = p;
        }
    }
    let mut trace = eet[0][0];
    add_scaled(&mut trace, &eet[1][1], 1.0);
    add_scaled(&mut trace, &eet[2][2], 1.0);
    let mut m = SMatrix::<f64, 10, 20>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let mut p = mul_lin(&trace, &e[i][j]);
            for v in &mut p {
                *v = -*v;
            }
            for k in 0..3 {
                add_scaled(&mut p, &mul_lin(&eet[i][k], &e[k][j]), 2.0);
            }
            for (c, v) in p.iter().enumerate() {
                m[(3 * i + j, c)] = *v;
            }
        }
    }
    let minor = |r1: usize, c1: usize, r2: usize, c2: usize| -> Poly {
        let a = mul_lin(&lin_poly(&e[r1][c1]), &e[r2][c2]);
        let b = mul_lin(&lin_poly(&e[r1][c2]), &e[r2][c1]);
        let mut out = a;
        add_scaled(&mut out, &b, -1.0);
        out
    };
    let mut det = [0.0; 20];
    add_scaled(&mut det, &mul_lin(&minor(1, 1, 2, 2), &e[0][0]), 1.0);
    add_scaled(&mut det, &mul_lin(&minor(1, 0, 2, 2), &e[0][1]), -1.0);
    add_scaled(&mut det, &mul_lin(&minor(1, 0, 2, 1), &e[0][2]), 1.0);
    for (c, v) in det.iter().enumerate() {
        m[(9, c)] = *v;
    }
    // 3. Gauss–Jordan on the cubic columns with partial pivoting.
    let scale = m.amax().max(1e-300);
    for col in 0..10 {
        let (mut piv, mut best) = (col, m[(col, col)].abs());
        for r in col + 1..10 {
            if m[(r, col)].abs() > best {
                best = m[(r, col)].abs();
                piv = r;
            }
        }
        if best <= 1e-12 * scale {
            return Err(deg("singular elimination template"));
        }
        m.swap_rows(col, piv);
        let inv = 1.0 / m[(col, col)];
        for c in col..20 {
            m[(col, c)] *= inv;
        }
        for r in 0..10 {
            if r != col {
                let f = m[(r, col)];
                if f != 0.0 {
                    for c in col..20 {
                        m[(r, c)] -= f * m[(col, c)];
                    }
                }
            }
        }
    }
    // 4. Action matrix of multiplication by x on b = monomials 10..20.
    let mut act = SMatrix::<f64, 10, 10>::zeros();
    for k in 0..10 {
        let target = MUL_TABLE[k][0];
        if target < 10 {
            // Cubic monomial: x·b_k = −Σ_j B[target, j]·b_j.
            for j in 0..10 {
                act[(k, j)] = -m[(target, 10 + j)];
            }
        } else {
            act[(k, target - 10)] = 1.0;
        }
    }
    if act.iter().any(|v| !v.is_finite()) {
        return Err(GeomError::NonFinite { what: WHAT });
    }
    let eig = act.schur().complex_eigenvalues();
    let mut out = Vec::with_capacity(10);
    for ev in eig.iter() {
        if ev.im.abs() > 1e-8 * (1.0 + ev.re.abs()) {
            continue;
        }
        let x = ev.re;
        let Some(b) = eigenvector(&act, x) else {
            continue;
        };
        if b[9].abs() <= 1e-12 * b.amax() {
            continue;
        }
        let (y, z) = (b[7] / b[9], b[8] / b[9]);
        let mut em = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                let l = &e[r][c];
                em[(r, c)] = l[0] * x + l[1] * y + l[2] * z + l[3];
            }
        }
        let n = em.norm();
        if n.is_finite() && n > 0.0 {
            out.push(em / n);
        }
    }
    Ok(out)
}

/// The eigenvector of `m` for the real eigenvalue `lambda` by two steps of inverse iteration.
fn eigenvector(m: &SMatrix<f64, 10, 10>, lambda: f64) -> Option<SMatrix<f64, 10, 1>> {
    let mut a = *m;
    let shift = lambda + 1e-10 * (1.0 + lambda.abs());
    for i in 0..10 {
        a[(i, i)] -= shift;
    }
    let lu = a.lu();
    let mut v = SMatrix::<f64, 10, 1>::repeat(1.0);
    for _ in 0..2 {
        v = lu.solve(&v)?;
        let n = v.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        v /= n;
    }
    Some(v)
}

/// The four `dst_from_src` poses `(R₁, t), (R₁, −t), (R₂, t), (R₂, −t)` of an essential
/// matrix (Hartley & Zisserman, Result 9.19), `‖t‖ = 1`.
///
/// # Errors
/// [`GeomError::NonFinite`] for a non-finite matrix, [`GeomError::Degenerate`] when `E` is
/// zero.
pub fn decompose_essential(e: &Matrix3<f64>) -> Result<[Pose; 4], GeomError> {
    const WHAT: &str = "decompose_essential";
    if e.iter().any(|v| !v.is_finite()) {
        return Err(GeomError::NonFinite { what: WHAT });
    }
    if e.norm() == 0.0 {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "zero matrix".into(),
        });
    }
    let svd = e.svd(true, true);
    let (Some(mut u), Some(mut vt)) = (svd.u, svd.v_t) else {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "SVD failed".into(),
        });
    };
    // Sort so that the smallest singular value is last.
    let sv = svd.singular_values;
    let imin = sv.imin();
    if imin != 2 {
        u.swap_columns(imin, 2);
        vt.swap_rows(imin, 2);
    }
    if u.determinant() < 0.0 {
        u.column_mut(2).neg_mut();
    }
    if vt.determinant() < 0.0 {
        vt.row_mut(2).neg_mut();
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let r1 = u * w * vt;
    let r2 = u * w.transpose() * vt;
    let t: Vector3<f64> = u.column(2).into_owned();
    Ok([
        Pose::new(r1, t),
        Pose::new(r1, -t),
        Pose::new(r2, t),
        Pose::new(r2, -t),
    ])
}

/// Depths `(d_src, d_dst)` of the point seen along `(src, 1)` and `(dst, 1)` under
/// `dst_from_src` (least-squares ray intersection), `None` for parallel rays.
fn depths(pose: &Pose, src: &Point2<f64>, dst: &Point2<f64>) -> Option<(f64, f64)> {
    // d1·R·f1 + t = d2·f2  ⇒  [R f1, −f2]·(d1, d2)ᵀ = −t.
    let a = pose.rotation * Vector3::new(src.x, src.y, 1.0);
    let b = Vector3::new(dst.x, dst.y, 1.0);
    let t = pose.translation;
    let (aa, ab, bb) = (a.dot(&a), a.dot(&b), b.dot(&b));
    let (at, bt) = (a.dot(&t), b.dot(&t));
    let den = aa * bb - ab * ab;
    if !(den > 1e-14 * aa * bb) {
        return None;
    }
    // Normal equations of min ‖d1·a − d2·b + t‖².
    let d1 = (ab * bt - bb * at) / den;
    let d2 = (aa * bt - ab * at) / den;
    Some((d1, d2))
}

/// A pose recovered from an essential matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct RecoveredPose {
    /// `dst_from_src` with `‖t‖ = 1`.
    pub dst_from_src: Pose,
    /// Indices of the correspondences triangulated in front of both cameras and closer than
    /// the distance threshold (OpenCV `recoverPose`'s mask).
    pub inliers: Vec<usize>,
}

/// Chooses among the four decompositions of `e` the pose that puts the most points in front
/// of both cameras (OpenCV `recoverPose`): a point counts when both depths are positive and
/// below `distance_threshold` (in units of the baseline, OpenCV default 50; far points carry no
/// information about the sign of `t`).
///
/// # Errors
/// Unequal lengths, non-finite values, an invalid threshold, or [`GeomError::Degenerate`] when
/// no point passes the test for any candidate.
pub fn recover_pose(
    e: &Matrix3<f64>,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    distance_threshold: f64,
) -> Result<RecoveredPose, GeomError> {
    const WHAT: &str = "recover_pose";
    check(WHAT, src, dst, 1)?;
    if !(distance_threshold > 0.0) {
        return Err(GeomError::InvalidParam {
            field: "distance_threshold",
            reason: format!("{distance_threshold}: expected > 0"),
        });
    }
    let cands = decompose_essential(e)?;
    let mut best: Option<(Pose, Vec<usize>)> = None;
    for pose in cands {
        let inl: Vec<usize> = (0..src.len())
            .filter(|&i| {
                depths(&pose, &src[i], &dst[i]).is_some_and(|(d1, d2)| {
                    d1 > 0.0 && d2 > 0.0 && d1 < distance_threshold && d2 < distance_threshold
                })
            })
            .collect();
        if best.as_ref().is_none_or(|b| inl.len() > b.1.len()) {
            best = Some((pose, inl));
        }
    }
    match best {
        Some((dst_from_src, inliers)) if !inliers.is_empty() => Ok(RecoveredPose {
            dst_from_src,
            inliers,
        }),
        _ => Err(GeomError::Degenerate {
            what: WHAT,
            reason: "no point in front of both cameras".into(),
        }),
    }
}

/// Projects a 3×3 matrix onto the essential manifold (singular values `(1, 1, 0)` up to scale,
/// `‖E‖_F = 1`).
#[must_use]
pub fn nearest_essential(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = svd.singular_values;
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    let mean = 0.5 * (s[idx[0]] + s[idx[1]]);
    if !(mean > 0.0) {
        return None;
    }
    s[idx[0]] = std::f64::consts::FRAC_1_SQRT_2;
    s[idx[1]] = std::f64::consts::FRAC_1_SQRT_2;
    s[idx[2]] = 0.0;
    Some(u * Matrix3::from_diagonal(&s) * vt)
}

/// Linear least-squares `E` from ≥ 8 normalised correspondences, projected onto the essential
/// manifold.
fn linear_essential(data: &[Correspondence]) -> Option<Matrix3<f64>> {
    if data.len() < 8 {
        return None;
    }
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (s, d) in data {
        let (s, d) = ([s.x, s.y, 1.0], [d.x, d.y, 1.0]);
        let row: [f64; 9] = std::array::from_fn(|k| d[k / 3] * s[k % 3]);
        for i in 0..9 {
            for j in i..9 {
                ata[(i, j)] += row[i] * row[j];
            }
        }
    }
    for i in 0..9 {
        for j in 0..i {
            ata[(i, j)] = ata[(j, i)];
        }
    }
    let eig = ata.symmetric_eigen();
    let imin = eig.eigenvalues.imin();
    // A null space of dimension > 1 (degenerate inlier set) makes the fit meaningless.
    let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    if ev[1] <= 1e-12 * ev[8].max(1e-300) {
        return None;
    }
    let v = eig.eigenvectors.column(imin);
    let m = Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
    nearest_essential(&m)
}

/// Signed Sampson error `dstᵀEsrc / ‖(E src)₁,₂, (Eᵀdst)₁,₂‖`.
fn signed_sampson(e: &Matrix3<f64>, s: &Point2<f64>, d: &Point2<f64>) -> f64 {
    let x = Vector3::new(s.x, s.y, 1.0);
    let xp = Vector3::new(d.x, d.y, 1.0);
    let ex = e * x;
    let etx = e.transpose() * xp;
    let den = (ex.x * ex.x + ex.y * ex.y + etx.x * etx.x + etx.y * etx.y).sqrt();
    if den > 0.0 { xp.dot(&ex) / den } else { 0.0 }
}

/// Sampson-error least squares over `E = [t]×·R`, parametrised around `(R₀, t₀)` by a rotation
/// increment `ω` (`R = exp(ω)·R₀`) and two tangent coordinates of the unit `t`.
struct SampsonProblem<'a> {
    data: &'a [Correspondence],
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    b1: Vector3<f64>,
    b2: Vector3<f64>,
}

impl SampsonProblem<'_> {
    fn essential(&self, x: &DVector<f64>) -> Matrix3<f64> {
        let r = crate::rotation::exp(&Vector3::new(x[0], x[1], x[2])) * self.r0;
        let t = (self.t0 + self.b1 * x[3] + self.b2 * x[4]).normalize();
        crate::rotation::skew(&t) * r
    }
}

impl LmProblem for SampsonProblem<'_> {
    fn num_params(&self) -> usize {
        5
    }
    fn num_residuals(&self) -> usize {
        self.data.len()
    }
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        let e = self.essential(x);
        for (o, (s, d)) in out.iter_mut().zip(self.data) {
            *o = signed_sampson(&e, s, d);
        }
    }
    fn jacobian(&self, x: &DVector<f64>, jac: &mut DMatrix<f64>) {
        // Central differences: the residuals are smooth and cheap; h ≈ ε^{1/3}.
        let h = 1e-6;
        for k in 0..5 {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let (ep, em) = (self.essential(&xp), self.essential(&xm));
            for (i, (s, d)) in self.data.iter().enumerate() {
                jac[(i, k)] = (signed_sampson(&ep, s, d) - signed_sampson(&em, s, d)) / (2.0 * h);
            }
        }
    }
}

/// Levenberg–Marquardt on the Sampson error of `data` from `e0` (at most `iterations` steps).
fn refine_essential(
    e0: &Matrix3<f64>,
    data: &[Correspondence],
    iterations: usize,
) -> Option<Matrix3<f64>> {
    if data.len() < 6 {
        return None;
    }
    let pose = decompose_essential(e0).ok()?[0];
    let t0 = pose.translation;
    let helper = if t0.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = t0.cross(&helper).normalize();
    let b2 = t0.cross(&b1);
    let problem = SampsonProblem {
        data,
        r0: pose.rotation,
        t0,
        b1,
        b2,
    };
    let params = LmParams {
        max_iterations: iterations,
        ..LmParams::default()
    };
    let rep = levenberg_marquardt(&problem, DVector::zeros(5), &params).ok()?;
    let e = problem.essential(&rep.x);
    let n = e.norm();
    (n.is_finite() && n > 0.0).then(|| e / n)
}

/// An essential matrix as a consensus model; residual: Sampson distance in normalised units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EssentialModel(pub Matrix3<f64>);

impl Model<Correspondence> for EssentialModel {
    fn residual(&self, d: &Correspondence) -> f64 {
        sampson_distance(&self.0, &d.0, &d.1)
    }
    fn residual_sq(&self, d: &Correspondence) -> f64 {
        crate::fundamental::sampson_distance_sq(&self.0, &d.0, &d.1)
    }
}

/// Five-point minimal solver; refit: Levenberg–Marquardt on the Sampson error over `(R, t)`
/// (10 steps from the current model), falling back to linear least squares on ≥ 8 inliers
/// projected onto the essential manifold.
#[derive(Clone, Copy, Debug, Default)]
pub struct EssentialEstimator;

impl Estimator<Correspondence> for EssentialEstimator {
    type Model = EssentialModel;
    fn min_samples(&self) -> usize {
        5
    }
    fn estimate(&self, sample: &[Correspondence], out: &mut Vec<EssentialModel>) {
        let src: [Point2<f64>; 5] = std::array::from_fn(|i| sample[i].0);
        let dst: [Point2<f64>; 5] = std::array::from_fn(|i| sample[i].1);
        if let Ok(es) = five_point(&src, &dst) {
            out.extend(es.into_iter().map(EssentialModel));
        }
    }
    fn refit(
        &self,
        inliers: &[Correspondence],
        current: &EssentialModel,
    ) -> Option<EssentialModel> {
        // Sampson-error LM from the current model; the linear fit only when LM is impossible.
        refine_essential(&current.0, inliers, 10)
            .or_else(|| linear_essential(inliers))
            .map(EssentialModel)
    }
}

/// Parameters of [`find_essential`] (OpenCV `findEssentialMat` defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EssentialParams {
    /// Consensus settings. `threshold` is the Sampson distance in *pixels* for
    /// [`find_essential`] (divided by the mean focal length internally, as OpenCV does) and in
    /// normalised units for [`find_essential_normalized`]. OpenCV defaults: threshold 1 px,
    /// confidence 0.999, 1000 iterations.
    pub ransac: RansacParams,
    /// Treat the input order as quality order and sample with PROSAC.
    pub prosac: bool,
}

impl Default for EssentialParams {
    fn default() -> Self {
        Self {
            ransac: RansacParams {
                threshold: 1.0,
                confidence: 0.999,
                max_iterations: 1000,
                ..RansacParams::default()
            },
            prosac: false,
        }
    }
}

impl EssentialParams {
    /// Checks every field.
    ///
    /// # Errors
    /// [`GeomError::InvalidParam`].
    pub fn validate(&self) -> Result<(), GeomError> {
        self.ransac.validate()
    }
}

/// The result of [`find_essential`].
#[derive(Clone, Debug, PartialEq)]
pub struct RobustEssential {
    /// `E` in normalised coordinates, `‖E‖_F = 1`.
    pub e: Matrix3<f64>,
    /// Indices of the inlier correspondences.
    pub inliers: Vec<usize>,
    /// Consensus iterations run.
    pub iterations: usize,
}

/// Validates a pinhole camera matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]` and returns its
/// inverse.
///
/// # Errors
/// [`GeomError::InvalidParam`] (field `k`) for non-positive focal lengths, a bottom row other
/// than `(0, 0, 1)` or non-finite entries.
pub fn invert_camera_matrix(k: &Matrix3<f64>) -> Result<Matrix3<f64>, GeomError> {
    let bad = |r: &str| GeomError::InvalidParam {
        field: "k",
        reason: r.into(),
    };
    if k.iter().any(|v| !v.is_finite()) {
        return Err(bad("non-finite camera matrix"));
    }
    if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0) {
        return Err(bad("focal lengths must be > 0"));
    }
    if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(2, 2)] != 1.0 {
        return Err(bad("expected an upper-triangular matrix with k[2][2] = 1"));
    }
    k.try_inverse().ok_or_else(|| bad("singular camera matrix"))
}

/// Normalised coordinates `K⁻¹·(u, v, 1)` of pixel points.
#[must_use]
pub fn normalize_points(k_inv: &Matrix3<f64>, px: &[Point2<f64>]) -> Vec<Point2<f64>> {
    px.iter()
        .map(|p| {
            let v = k_inv * Vector3::new(p.x, p.y, 1.0);
            Point2::new(v.x / v.z, v.y / v.z)
        })
        .collect()
}

/// Robust essential matrix from pixel correspondences seen by one camera `k` (OpenCV
/// `findEssentialMat(points1, points2, K, RANSAC, prob, threshold)`): the threshold in pixels
/// is divided by `(fx + fy) / 2`.
///
/// ```
/// use nalgebra::{Matrix3, Point2};
/// use stereotype_geom::essential::{find_essential, EssentialParams};
///
/// let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
/// let src = vec![Point2::new(320.0, 240.0); 4];
/// // Four points: too few for the five-point solver.
/// let r = find_essential(&src, &src, &k, &EssentialParams::default(), stereotype_testkit::rng(1));
/// assert!(r.is_err());
/// ```
///
/// # Errors
/// As [`find_essential_normalized`], plus [`GeomError::InvalidParam`] for a bad `k`.
pub fn find_essential<R: Rng>(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    k: &Matrix3<f64>,
    params: &EssentialParams,
    rng: R,
) -> Result<RobustEssential, GeomError> {
    check("find_essential", src, dst, 0)?;
    let k_inv = invert_camera_matrix(k)?;
    params.validate()?;
    let mut p = *params;
    p.ransac.threshold /= 0.5 * (k[(0, 0)] + k[(1, 1)]);
    find_essential_normalized(
        &normalize_points(&k_inv, src),
        &normalize_points(&k_inv, dst),
        &p,
        rng,
    )
}

/// Robust essential matrix from normalised correspondences (threshold in normalised units).
///
/// # Errors
/// [`GeomError::LengthMismatch`], [`GeomError::NonFinite`], [`GeomError::TooFewPoints`]
/// (fewer than 5), [`GeomError::InvalidParam`], or [`GeomError::Degenerate`] when no model has
/// support.
pub fn find_essential_normalized<R: Rng>(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &EssentialParams,
    rng: R,
) -> Result<RobustEssential, GeomError> {
    check("find_essential", src, dst, 5)?;
    params.validate()?;
    let data: Vec<Correspondence> = src.iter().copied().zip(dst.iter().copied()).collect();
    let mut c = Consensus::new(params.ransac, rng)?;
    let r = if params.prosac {
        c.run_prosac(&EssentialEstimator, &data)?
    } else {
        c.run(&EssentialEstimator, &data)?
    };
    Ok(RobustEssential {
        e: r.model.0,
        inliers: r.inliers,
        iterations: r.iterations,
    })
}

#[cfg(test)]
mod tests {
    //! Ground truth: seeded synthetic scenes (points 2–8 baselines in front of the first
    //! camera, a random rotation of up to ~0.3 rad and a unit baseline).
    //!
    //! Tolerances: the noiseless five-point solution is exact up to the conditioning of the
    //! 10 × 20 elimination (≈ 1e-12 relative on these scenes), hence rotation error < 1e-8 rad.
    //! With σ = 0.5 px noise at f = 800 px and ~700 inliers the least-squares rotation error is
    //! of the order σ/f/√n·(depth / baseline) ≈ 6e-4/26·5 ≈ 1e-4 rad ≈ 0.007° per axis, more
    //! for the rotation/translation ambiguity of a narrow field of view; measured over five
    //! seeds after the Sampson-error LM refit: 0.013°–0.050° rotation, 0.027°–0.060°
    //! translation direction. We assert 0.1° and 0.2° (2–3× the worst measured, well inside
    //! the issue's 0.5°); before the LM refit (linear 8-point refit only) the worst was 0.26°.
    use super::*;
    use crate::rotation;
    use rand::RngExt;

    struct Scene {
        dst_from_src: Pose,
        src: Vec<Point2<f64>>,
        dst: Vec<Point2<f64>>,
        is_inlier: Vec<bool>,
    }

    fn gauss(rng: &mut stereotype_testkit::ChaCha8Rng) -> f64 {
        // Box–Muller.
        let u1: f64 = rng.random_range(1e-12..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Pixel correspondences for `k`, noise `sigma` px, a fraction `outliers` replaced by random
    /// pixels.
    fn scene(seed: u64, n: usize, sigma: f64, outliers: f64, k: &Matrix3<f64>) -> Scene {
        let mut rng = stereotype_testkit::rng(seed);
        let rv = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        );
        let t = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        )
        .normalize();
        let dst_from_src = Pose::from_rvec_t(&rv, t);
        let (mut src, mut dst, mut is_inlier) = (vec![], vec![], vec![]);
        let proj = |p: &Vector3<f64>| {
            let q = k * p;
            Point2::new(q.x / q.z, q.y / q.z)
        };
        while src.len() < n {
            let z = rng.random_range(2.0..8.0);
            let p = Vector3::new(
                rng.random_range(-0.5..0.5) * z,
                rng.random_range(-0.4..0.4) * z,
                z,
            );
            let q = dst_from_src.transform(&p);
            if q.z < 0.5 {
                continue;
            }
            let out = (src.len() as f64) < outliers * n as f64;
            let a = proj(&p);
            let b = if out {
                Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
            } else {
                proj(&q)
            };
            let a = Point2::new(a.x + sigma * gauss(&mut rng), a.y + sigma * gauss(&mut rng));
            let b = Point2::new(b.x + sigma * gauss(&mut rng), b.y + sigma * gauss(&mut rng));
            src.push(a);
            dst.push(b);
            is_inlier.push(!out);
        }
        Scene {
            dst_from_src,
            src,
            dst,
            is_inlier,
        }
    }

    fn k() -> Matrix3<f64> {
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0)
    }

    fn rot_err(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        rotation::log(&(a.transpose() * b)).norm()
    }

    #[test]
    fn five_point_is_exact_on_noiseless_data() -> Result<(), GeomError> {
        let k_inv = invert_camera_matrix(&k())?;
        for seed in 0..50 {
            let s = scene(seed, 5, 0.0, 0.0, &k());
            let src = normalize_points(&k_inv, &s.src);
            let dst = normalize_points(&k_inv, &s.dst);
            let es = five_point(&src, &dst)?;
            assert!(!es.is_empty() && es.len() <= 10, "{} solutions", es.len());
            for e in &es {
                // Every solution satisfies the constraints and is essential.
                for (a, b) in src.iter().zip(&dst) {
                    let r = Vector3::new(b.x, b.y, 1.0).dot(&(e * Vector3::new(a.x, a.y, 1.0)));
                    assert!(r.abs() < 1e-10, "seed {seed}: residual {r}");
                }
                let sv = e.singular_values();
                let mut sv: Vec<f64> = sv.iter().copied().collect();
                sv.sort_by(f64::total_cmp);
                assert!(sv[0] < 1e-10 && (sv[2] - sv[1]).abs() < 1e-9, "{sv:?}");
            }
            let best = es
                .iter()
                .filter_map(|e| recover_pose(e, &src, &dst, 50.0).ok())
                .map(|r| {
                    (
                        rot_err(&r.dst_from_src.rotation, &s.dst_from_src.rotation),
                        (r.dst_from_src.translation - s.dst_from_src.translation).norm(),
                    )
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .ok_or(GeomError::NonFinite { what: "test" })?;
            assert!(best.0 < 1e-8, "seed {seed}: rotation error {}", best.0);
            assert!(best.1 < 1e-8, "seed {seed}: translation error {}", best.1);
        }
        Ok(())
    }

    #[test]
    fn decomposition_has_the_truth_and_cheirality_picks_it() -> Result<(), GeomError> {
        let s = scene(7, 100, 0.0, 0.0, &k());
        let k_inv = invert_camera_matrix(&k())?;
        let (src, dst) = (
            normalize_points(&k_inv, &s.src),
            normalize_points(&k_inv, &s.dst),
        );
        let e = rotation::skew(&s.dst_from_src.translation) * s.dst_from_src.rotation;
        let cands = decompose_essential(&e)?;
        let hits = cands
            .iter()
            .filter(|c| {
                rot_err(&c.rotation, &s.dst_from_src.rotation) < 1e-10
                    && (c.translation - s.dst_from_src.translation).norm() < 1e-10
            })
            .count();
        assert_eq!(hits, 1);
        let r = recover_pose(&(-e * 3.0), &src, &dst, 50.0)?;
        assert!(rot_err(&r.dst_from_src.rotation, &s.dst_from_src.rotation) < 1e-10);
        assert!((r.dst_from_src.translation - s.dst_from_src.translation).norm() < 1e-10);
        assert_eq!(r.inliers.len(), 100);
        Ok(())
    }

    #[test]
    fn robust_essential_with_noise_and_30_percent_outliers() -> Result<(), GeomError> {
        let k_inv = invert_camera_matrix(&k())?;
        for seed in 0..5 {
            let s = scene(100 + seed, 1000, 0.5, 0.3, &k());
            let r = find_essential(
                &s.src,
                &s.dst,
                &k(),
                &EssentialParams::default(),
                stereotype_testkit::rng(seed),
            )?;
            let (src, dst) = (
                normalize_points(&k_inv, &s.src),
                normalize_points(&k_inv, &s.dst),
            );
            let si: Vec<_> = r.inliers.iter().map(|&i| src[i]).collect();
            let di: Vec<_> = r.inliers.iter().map(|&i| dst[i]).collect();
            let p = recover_pose(&r.e, &si, &di, 50.0)?;
            let re = rot_err(&p.dst_from_src.rotation, &s.dst_from_src.rotation);
            let te = p
                .dst_from_src
                .translation
                .angle(&s.dst_from_src.translation);
            assert!(re.to_degrees() < 0.1, "seed {seed}: rotation error {re}");
            assert!(te.to_degrees() < 0.2, "seed {seed}: translation angle {te}");
            // The Sampson distance of a true inlier is ≈ N(0, σ²) (σ = 0.5 px in each image,
            // projected on the epipolar normal and divided by √2 by the Sampson normalisation),
            // so a 1 px threshold keeps ≈ 95 % of them (measured: 95–96 %); an outlier
            // survives only when it falls within 1 px of its epipolar line (a 2 px band of a
            // ≈ 600 px line segment: ≈ 1 %, i.e. ≈ 3 of 300).
            let good = r.inliers.iter().filter(|&&i| s.is_inlier[i]).count();
            assert!(good >= 630, "seed {seed}: {good} true inliers kept");
            assert!(
                r.inliers.len() - good < 15,
                "seed {seed}: {} outliers",
                r.inliers.len() - good
            );
        }
        Ok(())
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let p = vec![Point2::new(0.1, 0.2); 10];
        assert!(matches!(
            five_point(&p, &p),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(matches!(
            five_point(&p[..4], &p[..4]),
            Err(GeomError::TooFewPoints { .. })
        ));
        let mut q = p.clone();
        q[2].y = f64::NAN;
        assert!(matches!(
            five_point(&q, &p),
            Err(GeomError::NonFinite { .. })
        ));
        assert!(matches!(
            five_point(&p[..6], &p[..5]),
            Err(GeomError::LengthMismatch { .. })
        ));
        let r = find_essential_normalized(
            &p,
            &p,
            &EssentialParams::default(),
            stereotype_testkit::rng(0),
        );
        assert!(matches!(r, Err(GeomError::Degenerate { .. })), "{r:?}");
        let bad_k = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            find_essential(
                &p,
                &p,
                &bad_k,
                &EssentialParams::default(),
                stereotype_testkit::rng(0)
            ),
            Err(GeomError::InvalidParam { .. })
        ));
        assert!(decompose_essential(&Matrix3::zeros()).is_err());
        assert!(recover_pose(&Matrix3::identity(), &p, &p, 0.0).is_err());
    }
}
