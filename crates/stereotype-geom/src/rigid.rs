//! Rigid (and similarity) alignment of 3-D point sets: Kabsch / Umeyama (Umeyama 1991,
//! "Least-squares estimation of transformation parameters between two point patterns"): the
//! rotation from the SVD of the cross-covariance with the reflection fix, optional scale.

use nalgebra::{Matrix3, Point3};

use crate::GeomError;
use crate::pose::Pose;

/// `dst ≈ scale · R · src + t` as `dst_from_src` plus the scale (1 for a rigid fit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Rotation and translation.
    pub dst_from_src: Pose,
    /// Scale factor.
    pub scale: f64,
}

/// Least-squares `dst ≈ s·R·src + t` over corresponding points (Kabsch when `with_scale` is
/// false, Umeyama otherwise).
///
/// # Errors
/// Fewer than 3 points, unequal lengths, non-finite values, or [`GeomError::Degenerate`] when
/// the source points are collinear or coincide (the rotation about their line is free).
pub fn align(
    src: &[Point3<f64>],
    dst: &[Point3<f64>],
    with_scale: bool,
) -> Result<Similarity, GeomError> {
    const WHAT: &str = "rigid align";
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what: WHAT,
            a: src.len(),
            b: dst.len(),
        });
    }
    if src.len() < 3 {
        return Err(GeomError::TooFewPoints {
            what: WHAT,
            needed: 3,
            got: src.len(),
        });
    }
    if src
        .iter()
        .chain(dst)
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(GeomError::NonFinite { what: WHAT });
    }
    let n = src.len() as f64;
    let ms = src
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
        / n;
    let md = dst
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
        / n;
    let mut cov = Matrix3::zeros();
    let mut var_s = 0.0;
    for (s, d) in src.iter().zip(dst) {
        let (a, b) = (s.coords - ms, d.coords - md);
        cov += b * a.transpose();
        var_s += a.norm_squared();
    }
    cov /= n;
    var_s /= n;
    let svd = cov.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "SVD failed".into(),
        });
    };
    let mut sv: Vec<(f64, usize)> = svd.singular_values.iter().copied().zip(0..3).collect();
    sv.sort_by(|a, b| b.0.total_cmp(&a.0));
    // Collinear/coincident sources: the second singular value of the source scatter vanishes;
    // checked on the source spread directly.
    let mut scat = Matrix3::zeros();
    for s in src {
        let a = s.coords - ms;
        scat += a * a.transpose();
    }
    let mut ev: Vec<f64> = scat.symmetric_eigen().eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    if !(ev[1] > 1e-12 * ev[0] && ev[0] > 0.0) {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "source points are collinear or coincide".into(),
        });
    }
    let mut d = Matrix3::identity();
    if (u.determinant() * vt.determinant()) < 0.0 {
        d[(2, 2)] = -1.0;
    }
    // Put the reflection on the smallest singular value: SVD order from nalgebra is not
    // guaranteed, so build diag in nalgebra's order.
    let smallest = sv[2].1;
    let mut dd = Matrix3::identity();
    if d[(2, 2)] < 0.0 {
        dd[(smallest, smallest)] = -1.0;
    }
    let r = u * dd * vt;
    let scale = if with_scale {
        let tr: f64 = (0..3).map(|i| svd.singular_values[i] * dd[(i, i)]).sum();
        tr / var_s
    } else {
        1.0
    };
    let t = md - scale * r * ms;
    Ok(Similarity {
        dst_from_src: Pose::new(r, t),
        scale,
    })
}
