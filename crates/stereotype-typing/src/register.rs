//! Stage 2: keyboard registration — where the layout's keys are in the rectified left camera.
//!
//! 1. **Plane from depth.** Semi-global matching on one rectified pair, every second pixel
//!    back-projected, and a RANSAC plane: the dominant plane (usually the desk). A second plane
//!    parallel to it and 6–45 mm away is the key tops of a mechanical keyboard; without one the
//!    keyboard is flat (printed on paper) and lies in the desk plane.
//! 2. **Position in the plane.** The rectified image is resampled onto the key-top plane (an
//!    orthographic top view, 1 mm per pixel; the gaps between the keys of a row also on a
//!    plane `gap_depth_mm` lower, where the plate shows with parallax). A placement's score is
//!    the normalised cross-correlation of those grey values with +1 inside every key cell and
//!    −1 on its border (a key's inside is brighter than the gaps on every keyboard we know),
//!    over the samples seen (at least half of them); chromatic pixels (skin, wood) are left
//!    out. An exhaustive search over rotation (±25°)
//!    and translation at 4 mm, then refinement at 2 mm and 1 mm, finds the placement. This is
//!    direct alignment to the layout's appearance rather than sparse features, because
//!    keyboards are periodic and sparse descriptors are ambiguous on them.
//! 3. Or the user gives the four corners of the layout's outline in the left image
//!    ([`RegistrationParams::corners`]), and only the plane comes from depth.
//! 4. Afterwards [`KeyboardDrift`] follows a keyboard that slides on the desk.

// `!(x > t)` is deliberate throughout: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use stereotype_core::{Image, ImageView, Rgb8, color::gray_from_rgb};
use stereotype_geom::Pose;
use stereotype_geom::plane::{Plane, fit_plane, fit_plane_robust};
use stereotype_geom::ransac::RansacParams;
use stereotype_layout::Layout;
use stereotype_stereo::{SgmMatcher, SgmParams};

use crate::TypingError;
use crate::rectify::StereoGeometry;

/// Parameters of [`register_keyboard`].
#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationParams {
    /// Disparities searched by the matcher (multiple of 16; default 128: from ~240 mm to
    /// infinity at f = 512 px, B = 60 mm).
    pub num_disparities: u32,
    /// RANSAC inlier distance for the planes (mm; default 3).
    pub plane_threshold_mm: f64,
    /// Height range above (or below) the first plane searched for the second (mm).
    pub key_band_mm: [f64; 2],
    /// Smallest number of inliers for the second plane to count as key tops.
    pub min_key_inliers: usize,
    /// Rotation searched about the camera's x direction (degrees, ±).
    pub max_angle_deg: f64,
    /// The layout's outline corners in the left rectified image (top-left, top-right,
    /// bottom-right, bottom-left of [`Layout::bounds`]); when set, no appearance search.
    pub corners: Option<[(f64, f64); 4]>,
    /// Depth below the key tops where the gaps between caps show the plate (mm; default 6:
    /// caps stand 6–9 mm above the plate). Unused for printed keyboards.
    pub gap_depth_mm: f64,
    /// Pixels with `2R − G − B` above this (skin, wood) are not keyboard (default 40).
    pub chroma_threshold: f64,
    /// Seed of the RANSAC sampler.
    pub seed: u64,
}

impl Default for RegistrationParams {
    fn default() -> Self {
        Self {
            num_disparities: 128,
            plane_threshold_mm: 3.0,
            key_band_mm: [6.0, 45.0],
            min_key_inliers: 500,
            max_angle_deg: 25.0,
            corners: None,
            gap_depth_mm: 6.0,
            chroma_threshold: 40.0,
            seed: 7,
        }
    }
}

/// Where the keyboard is: its frame in the rectified left camera (DESIGN.md §3: X = u,
/// Y = v, Z into the keys; the origin is the layout's (0, 0) on the key-top plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyboardPose {
    /// `X_cam = R·X_kb + t` (mm).
    pub cam_from_keyboard: Pose,
    /// True when no key-top plane above the desk was found (a printed keyboard).
    pub printed: bool,
    /// Appearance score of the placement: correlation of the image with the layout's key
    /// cells (+1) and gaps (−1), in [−1, 1]; NaN when the corners were given.
    pub score: f64,
}

impl KeyboardPose {
    /// `(u, v, height)` of a camera-frame point: layout coordinates and height above the key
    /// tops (mm, + up).
    #[must_use]
    pub fn to_keyboard(&self, p: &Point3<f64>) -> [f64; 3] {
        let q = self.cam_from_keyboard.rotation.transpose()
            * (p.coords - self.cam_from_keyboard.translation);
        [q.x, q.y, -q.z]
    }

    /// The camera-frame point at layout `(u, v)` and `height` above the key tops.
    #[must_use]
    pub fn to_camera(&self, u: f64, v: f64, height: f64) -> Point3<f64> {
        Point3::from(
            self.cam_from_keyboard.rotation * Vector3::new(u, v, -height)
                + self.cam_from_keyboard.translation,
        )
    }

    /// The key-top plane's unit normal pointing up (away from the keys), camera frame.
    #[must_use]
    pub fn up(&self) -> Vector3<f64> {
        -self.cam_from_keyboard.rotation.column(2).into_owned()
    }
}

/// What registration measured on the way, for overlays and diagnostics.
#[derive(Clone, Debug)]
pub struct Registration {
    /// The result.
    pub pose: KeyboardPose,
    /// The dominant plane (camera frame, normal toward the camera).
    pub desk: Plane,
    /// The key-top plane (equal to `desk` for a printed keyboard).
    pub keys: Plane,
    /// Disparity of the registration pair (NaN = none).
    pub disparity: Image<f32>,
}

fn oriented(mut p: Plane) -> Plane {
    // Camera at the origin: signed distance of the origin is d; make it positive.
    if p.d < 0.0 {
        p.normal = -p.normal;
        p.d = -p.d;
    }
    p
}

/// Registers `layout` in a rectified pair (full rectified images, left reference).
///
/// # Errors
/// [`TypingError::Registration`] when no plane or no placement is found; matcher errors.
pub fn register_keyboard(
    left: &ImageView<'_, Rgb8>,
    right: &ImageView<'_, Rgb8>,
    geometry: &StereoGeometry,
    layout: &Layout,
    params: &RegistrationParams,
) -> Result<Registration, TypingError> {
    let gl = gray_from_rgb(left);
    let gr = gray_from_rgb(right);
    let mut sgm = SgmMatcher::new(SgmParams {
        num_disparities: params.num_disparities,
        ..SgmParams::default()
    })?;
    let disparity = sgm.compute_alloc(&gl.view(), &gr.view())?;
    // Every other pixel with a disparity, and whether it is chromatic (skin, wood): the key
    // plane is searched among the grey ones only, so hands held above the keys (as big as a
    // numpad) cannot pass for it.
    let (mut pts, mut chromatic) = (Vec::new(), Vec::new());
    for y in (0..disparity.height()).step_by(2) {
        for (x, &d) in disparity.row(y).iter().enumerate().step_by(2) {
            if d.is_finite()
                && let Some(p) = geometry.point(x as f64, y as f64, f64::from(d))
            {
                let c = left.row(y)[x];
                let chroma = 2.0 * f64::from(c[0]) - f64::from(c[1]) - f64::from(c[2]);
                pts.push(p);
                chromatic.push(chroma > params.chroma_threshold);
            }
        }
    }
    let fail = |reason: String| TypingError::Registration { reason };
    if pts.len() < 500 {
        return Err(fail(format!(
            "only {} pixels have a disparity in the first frame (is the pair rectified and textured?)",
            pts.len()
        )));
    }
    let rp = RansacParams {
        threshold: params.plane_threshold_mm,
        max_iterations: 500,
        ..RansacParams::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let (p1, _) = fit_plane_robust(&pts, &rp, &mut rng)
        .map_err(|e| fail(format!("no dominant plane: {e}")))?;
    let p1 = oriented(p1);
    let [lo, hi] = params.key_band_mm;
    let mut band: Vec<Point3<f64>> = pts
        .iter()
        .zip(&chromatic)
        .filter(|&(p, &c)| {
            let h = p1.signed_distance(p).abs();
            !c && h >= lo && h <= hi
        })
        .map(|(p, _)| *p)
        .collect();
    // Candidate (desk, keys, printed) planes, best first: up to three planes parallel to the
    // first one in the band, then the first plane itself (a printed keyboard lies on the desk).
    let mut candidates = Vec::new();
    for _ in 0..3 {
        if band.len() < params.min_key_inliers {
            break;
        }
        let Ok((p2, inl)) = fit_plane_robust(
            &band,
            &RansacParams {
                threshold: 2.0,
                ..rp
            },
            &mut rng,
        ) else {
            break;
        };
        if inl.len() < params.min_key_inliers {
            break;
        }
        let p2 = oriented(p2);
        if p2.normal.dot(&p1.normal) > 10f64.to_radians().cos() {
            let mean_h = inl
                .iter()
                .map(|&i| p1.signed_distance(&band[i]))
                .sum::<f64>()
                / inl.len() as f64;
            candidates.push(if mean_h > 0.0 {
                (p1, p2, false)
            } else {
                (p2, p1, false)
            });
        }
        let mut keep = vec![true; band.len()];
        for &i in &inl {
            keep[i] = false;
        }
        let mut k = keep.iter();
        band.retain(|_| *k.next().unwrap_or(&true));
    }
    candidates.push((p1, p1, true));
    let mut first_error = None;
    let mut found = None;
    for &(desk, keys, printed) in &candidates {
        let placed = match params.corners {
            Some(c) => pose_from_corners(&keys, geometry, layout, c, printed),
            None => {
                let inliers: Vec<Point3<f64>> = pts
                    .iter()
                    .filter(|p| keys.signed_distance(p).abs() < params.plane_threshold_mm)
                    .copied()
                    .collect();
                search_layout(left, geometry, layout, &keys, &inliers, params, printed)
            }
        };
        match placed {
            Ok(pose) => {
                found = Some((desk, keys, pose));
                break;
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    let Some((desk, mut keys, pose)) = found else {
        return Err(first_error.unwrap_or_else(|| fail("no key-top plane".into())));
    };
    // Refit the key plane on the key cells (inset) only, which excludes hands and case.
    let on_keys: Vec<Point3<f64>> = pts
        .iter()
        .filter(|p| {
            let [u, v, h] = pose.to_keyboard(p);
            h.abs() < 2.5
                && layout.key_at(u, v).is_some_and(|k| {
                    let r = k.rect;
                    u > r.u + 4.0 && u < r.u + r.w - 4.0 && v > r.v + 4.0 && v < r.v + r.h - 4.0
                })
        })
        .copied()
        .collect();
    let mut pose = pose;
    if on_keys.len() >= 200
        && let Ok(p) = fit_plane(&on_keys)
    {
        let p = oriented(p);
        if p.normal.dot(&keys.normal) > 3f64.to_radians().cos() {
            keys = p;
            pose = repose_on_plane(&pose, &keys);
        }
    }
    Ok(Registration {
        pose,
        desk,
        keys,
        disparity,
    })
}

/// Moves a pose onto `plane` keeping its in-plane placement (projects origin and axes).
fn repose_on_plane(pose: &KeyboardPose, plane: &Plane) -> KeyboardPose {
    let n = plane.normal;
    let r = pose.cam_from_keyboard.rotation;
    let o = pose.cam_from_keyboard.translation;
    let o = o - n * (n.dot(&o) + plane.d);
    let u = (r.column(0) - n * n.dot(&r.column(0))).normalize();
    let z = -n;
    let v = z.cross(&u);
    KeyboardPose {
        cam_from_keyboard: Pose::new(Matrix3::from_columns(&[u, v, z]), o),
        ..*pose
    }
}

/// A 2D frame on a plane: origin, right and toward-the-camera directions.
struct PlaneFrame {
    o: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    n: Vector3<f64>,
}

impl PlaneFrame {
    fn new(plane: &Plane) -> Self {
        let n = plane.normal;
        let x = Vector3::x();
        let e1 = (x - n * n.dot(&x)).normalize();
        let e2 = -n.cross(&e1);
        Self {
            o: -plane.d * n,
            e1,
            e2,
            n,
        }
    }
    fn point(&self, a: f64, b: f64) -> Point3<f64> {
        Point3::from(self.o + self.e1 * a + self.e2 * b)
    }
    fn coords(&self, p: &Point3<f64>) -> (f64, f64) {
        let q = p.coords - self.o;
        (q.dot(&self.e1), q.dot(&self.e2))
    }
    /// The pose of a layout placed with its centre `c` at plane `(ta, tb)`, rotated by `theta`.
    fn pose(&self, c: (f64, f64), theta: f64, ta: f64, tb: f64) -> Pose {
        let (s, co) = theta.sin_cos();
        let a0 = ta + co * -c.0 - s * -c.1;
        let b0 = tb + s * -c.0 + co * -c.1;
        let u = self.e1 * co + self.e2 * s;
        let v = -self.e1 * s + self.e2 * co;
        let z = -self.n;
        Pose::new(
            Matrix3::from_columns(&[u, v, z]),
            self.o + self.e1 * a0 + self.e2 * b0,
        )
    }
}

/// Layout sample points relative to the layout centre: inside key cells and on their borders.
struct Template {
    inside: Vec<(f64, f64)>,
    /// On the keys' left and right edges, between two keys of a row: sampled on the gap plane.
    gaps: Vec<(f64, f64)>,
    /// On the keys' far and near edges, between two rows: sampled on the key tops (see
    /// [`TopView::score`]).
    row_gaps: Vec<(f64, f64)>,
}

impl Template {
    /// `paper_margin`: also sample a band 3–9 mm outside the keys as "inside" (the blank
    /// paper around a printed keyboard), which breaks the row-periodicity of the key grid.
    fn new(layout: &Layout, step: f64, paper_margin: bool) -> Self {
        let b = layout.bounds();
        let (cu, cv) = (b.u + b.w / 2.0, b.v + b.h / 2.0);
        let mut inside = Vec::new();
        if paper_margin {
            for off in [3.0, 6.0, 9.0] {
                let (u0, u1, v0, v1) = (b.u - off, b.u + b.w + off, b.v - off, b.v + b.h + off);
                let nu = ((u1 - u0) / step).ceil() as usize;
                let nv = ((v1 - v0) / step).ceil() as usize;
                for i in 0..=nu {
                    let u = u0 + (u1 - u0) * i as f64 / nu as f64;
                    inside.push((u - cu, v0 - cv));
                    inside.push((u - cu, v1 - cv));
                }
                for j in 1..nv {
                    let v = v0 + (v1 - v0) * j as f64 / nv as f64;
                    inside.push((u0 - cu, v - cv));
                    inside.push((u1 - cu, v - cv));
                }
            }
        }
        let mut gaps = Vec::new();
        let mut row_gaps = Vec::new();
        for k in layout.keys() {
            let r = k.rect;
            let inset = 4.0f64.min(r.w / 3.0).min(r.h / 3.0);
            let nu = ((r.w - 2.0 * inset) / step).floor() as usize + 1;
            let nv = ((r.h - 2.0 * inset) / step).floor() as usize + 1;
            for i in 0..nu {
                for j in 0..nv {
                    let u = if nu == 1 {
                        r.u + r.w / 2.0
                    } else {
                        r.u + inset + (r.w - 2.0 * inset) * i as f64 / (nu - 1) as f64
                    };
                    let v = if nv == 1 {
                        r.v + r.h / 2.0
                    } else {
                        r.v + inset + (r.h - 2.0 * inset) * j as f64 / (nv - 1) as f64
                    };
                    inside.push((u - cu, v - cv));
                }
            }
            let per_u = ((r.w / step).round() as usize).max(1);
            let per_v = ((r.h / step).round() as usize).max(1);
            for i in 0..per_u {
                let u = r.u + (i as f64 + 0.5) * r.w / per_u as f64;
                row_gaps.push((u - cu, r.v - cv));
                row_gaps.push((u - cu, r.v + r.h - cv));
            }
            for j in 0..per_v {
                let v = r.v + (j as f64 + 0.5) * r.h / per_v as f64;
                gaps.push((r.u - cu, v - cv));
                gaps.push((r.u + r.w - cu, v - cv));
            }
        }
        Self {
            inside,
            gaps,
            row_gaps,
        }
    }

    fn len(&self) -> usize {
        self.inside.len() + self.gaps.len() + self.row_gaps.len()
    }
}

/// A top view of the plane: grey per cell, NaN where the plane is not seen.
struct TopView {
    img: Image<f32>,
    /// The same cells on the plane `gap_depth` below the key tops, where the gaps between caps
    /// show the keyboard's plate (seen with parallax from a tilted camera).
    low: Image<f32>,
    a0: f64,
    b0: f64,
    scale: f64,
}

impl TopView {
    fn sample(&self, img: &Image<f32>, a: f64, b: f64) -> f32 {
        let x = (a - self.a0) / self.scale;
        let y = (b - self.b0) / self.scale;
        let (w, h) = (img.width() as f64, img.height() as f64);
        if !(x >= 0.0 && y >= 0.0 && x < w - 1.0 && y < h - 1.0) {
            return f32::NAN;
        }
        let (xi, yi) = (x as usize, y as usize);
        let (fx, fy) = ((x - xi as f64) as f32, (y - yi as f64) as f32);
        let r0 = img.row(yi);
        let r1 = img.row(yi + 1);
        let top = r0[xi] * (1.0 - fx) + r0[xi + 1] * fx;
        let bot = r1[xi] * (1.0 - fx) + r1[xi + 1] * fx;
        top * (1.0 - fy) + bot * fy
    }

    fn half(&self) -> TopView {
        let halve = |s: &Image<f32>| {
            let (w, h) = (s.width() / 2, s.height() / 2);
            Image::from_fn(w.max(1), h.max(1), |x, y| {
                let v = s.row(2 * y)[2 * x]
                    + s.row(2 * y)[(2 * x + 1).min(s.width() - 1)]
                    + s.row((2 * y + 1).min(s.height() - 1))[2 * x]
                    + s.row((2 * y + 1).min(s.height() - 1))[(2 * x + 1).min(s.width() - 1)];
                v / 4.0
            })
        };
        TopView {
            img: halve(&self.img),
            low: halve(&self.low),
            a0: self.a0 + self.scale / 2.0,
            b0: self.b0 + self.scale / 2.0,
            scale: self.scale * 2.0,
        }
    }

    /// Score of the template placed at `(ta, tb)` rotated by `theta`: the normalised
    /// cross-correlation of the samples with +1 inside keys and −1 on the gaps (in [−1, 1]).
    ///
    /// The gaps between two keys of a row are sampled on the plane `gap_depth` below the key
    /// tops, where the plate shows between the caps. Those between two rows are sampled on the
    /// key tops: the camera looks along the columns, so past a cap's edge it sees the next
    /// cap's wall, not the plate, and the wall lies in the gap where it meets the key-top
    /// plane (sampled lower, the gap's point falls on a cap top, and the placement slid 4–6 mm
    /// along the columns to put its row gaps on darker pixels; docs/algorithms/typing.md).
    fn score(&self, t: &Template, theta: f64, ta: f64, tb: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let mut acc = Ncc::default();
        for (pts, sign, img) in [
            (&t.inside, 1.0, &self.img),
            (&t.gaps, -1.0, &self.low),
            (&t.row_gaps, -1.0, &self.img),
        ] {
            for &(u, v) in pts.iter() {
                let g = self.sample(img, ta + c * u - s * v, tb + s * u + c * v);
                if g.is_finite() {
                    acc.add(f64::from(g), sign);
                }
            }
        }
        acc.value(t.len())
    }

    /// [`Self::score`] for every integer-pixel placement centre in `[i0, i1) × [j0, j1)` at
    /// one rotation, with the template rounded to whole pixels (the coarse search).
    fn scores_coarse(
        &self,
        t: &Template,
        theta: f64,
        (i0, i1): (usize, usize),
        (j0, j1): (usize, usize),
        out: &mut Vec<(f64, f64, f64, f64)>,
    ) {
        let (s, c) = theta.sin_cos();
        // (dx, dy, label, sampled on the gap plane)
        let offs: Vec<(isize, isize, f64, bool)> = t
            .inside
            .iter()
            .map(|p| (p, 1.0, false))
            .chain(t.gaps.iter().map(|p| (p, -1.0, true)))
            .chain(t.row_gaps.iter().map(|p| (p, -1.0, false)))
            .map(|(&(u, v), sign, low)| {
                (
                    ((c * u - s * v) / self.scale).round() as isize,
                    ((s * u + c * v) / self.scale).round() as isize,
                    sign,
                    low,
                )
            })
            .collect();
        let (w, h) = (self.img.width() as isize, self.img.height() as isize);
        for j in j0..j1 {
            for i in i0..i1 {
                let mut acc = Ncc::default();
                for &(dx, dy, sign, low) in &offs {
                    let (x, y) = (i as isize + dx, j as isize + dy);
                    if x >= 0 && y >= 0 && x < w && y < h {
                        let img = if low { &self.low } else { &self.img };
                        let g = img.row(y as usize)[x as usize];
                        if g.is_finite() {
                            acc.add(f64::from(g), sign);
                        }
                    }
                }
                let v = acc.value(offs.len());
                if v.is_finite() {
                    out.push((
                        v,
                        theta,
                        self.a0 + i as f64 * self.scale,
                        self.b0 + j as f64 * self.scale,
                    ));
                }
            }
        }
    }
}

/// Running sums for a normalised cross-correlation of grey values with ±1 labels.
#[derive(Default)]
struct Ncc {
    n: f64,
    sx: f64,
    sxx: f64,
    st: f64,
    stx: f64,
}

impl Ncc {
    fn add(&mut self, x: f64, t: f64) {
        self.n += 1.0;
        self.sx += x;
        self.sxx += x * x;
        self.st += t;
        self.stx += t * x;
    }
    /// The NCC, or −∞ when fewer than half of `expected` samples were seen.
    ///
    /// Not weighted by the fraction seen: that weight pulled a keypad half under the typing
    /// hand toward its uncovered side (the simulated numpad's placement 3.8 mm off along the
    /// columns in four of five clips, against 0.3 mm or less unweighted), and the periodic
    /// placements it was meant to keep out (a key over, the outer keys on the desk) lose by
    /// the case or the paper border their key cells then cover.
    fn value(&self, expected: usize) -> f64 {
        if self.n < 0.5 * expected as f64 || self.n < 8.0 {
            return f64::NEG_INFINITY;
        }
        let n = self.n;
        let cov = self.stx - self.st * self.sx / n;
        let vx = self.sxx - self.sx * self.sx / n;
        let vt = n - self.st * self.st / n;
        if !(vx > 1e-9 && vt > 1e-9) {
            return f64::NEG_INFINITY;
        }
        cov / (vx * vt).sqrt()
    }
}

/// Grey at a sub-pixel position, or NaN outside the image or where the colour is chromatic
/// (skin, wood: not part of a keyboard's grey or black-and-white pattern).
fn sample_rgb(img: &ImageView<'_, Rgb8>, x: f64, y: f64, chroma: f64) -> f32 {
    let (w, h) = (img.width() as f64, img.height() as f64);
    if !(x >= 0.0 && y >= 0.0 && x < w - 1.0 && y < h - 1.0) {
        return f32::NAN;
    }
    let (xi, yi) = (x as usize, y as usize);
    let (fx, fy) = (x - xi as f64, y - yi as f64);
    let r0 = img.row(yi);
    let r1 = img.row(yi + 1);
    let mut c = [0.0f64; 3];
    for (k, ck) in c.iter_mut().enumerate() {
        let top = f64::from(r0[xi][k]) * (1.0 - fx) + f64::from(r0[xi + 1][k]) * fx;
        let bot = f64::from(r1[xi][k]) * (1.0 - fx) + f64::from(r1[xi + 1][k]) * fx;
        *ck = top * (1.0 - fy) + bot * fy;
    }
    if 2.0 * c[0] - c[1] - c[2] > chroma {
        return f32::NAN;
    }
    (0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]) as f32
}

/// `rgb` holds the rectified left image's rows from `y0` on (a region of interest; 0 for the
/// whole frame).
#[allow(clippy::too_many_arguments)]
fn top_view(
    rgb: &ImageView<'_, Rgb8>,
    y0: usize,
    geometry: &StereoGeometry,
    frame: &PlaneFrame,
    range: [f64; 4],
    scale: f64,
    gap_depth: f64,
    chroma: f64,
) -> TopView {
    let [a0, a1, b0, b1] = range;
    let w = (((a1 - a0) / scale).ceil() as usize).clamp(8, 1500);
    let h = (((b1 - b0) / scale).ceil() as usize).clamp(8, 1500);
    let at = |i: usize, j: usize, depth: f64| {
        let p = frame.point(a0 + i as f64 * scale, b0 + j as f64 * scale);
        let p = Point3::from(p.coords - frame.n * depth);
        match geometry.project(&p) {
            Some((x, y, _)) => sample_rgb(rgb, x, y - y0 as f64, chroma),
            None => f32::NAN,
        }
    };
    let img = Image::from_fn(w, h, |i, j| at(i, j, 0.0));
    let low = if gap_depth > 0.0 {
        Image::from_fn(w, h, |i, j| at(i, j, gap_depth))
    } else {
        img.clone()
    };
    TopView {
        img,
        low,
        a0,
        b0,
        scale,
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The best of the placements around `c` (score, angle, plane `a`, `b`): 9 angles `da` apart
/// times 7 × 7 positions `dt` apart, `c` itself included (rescored on `view`).
fn refine(
    view: &TopView,
    t: &Template,
    c: (f64, f64, f64, f64),
    da: f64,
    dt: f64,
) -> (f64, f64, f64, f64) {
    let mut best = c;
    best.0 = view.score(t, c.1, c.2, c.3);
    for k in -4..=4 {
        for i in -3..=3 {
            for j in -3..=3 {
                let th = c.1 + f64::from(k) * da;
                let (ta, tb) = (c.2 + f64::from(i) * dt, c.3 + f64::from(j) * dt);
                let s = view.score(t, th, ta, tb);
                if s > best.0 {
                    best = (s, th, ta, tb);
                }
            }
        }
    }
    best
}

/// Exhaustive coarse search and two refinements of the layout's placement in the plane.
fn search_layout(
    rgb: &ImageView<'_, Rgb8>,
    geometry: &StereoGeometry,
    layout: &Layout,
    keys: &Plane,
    inliers: &[Point3<f64>],
    params: &RegistrationParams,
    printed: bool,
) -> Result<KeyboardPose, TypingError> {
    let frame = PlaneFrame::new(keys);
    if inliers.len() < 100 {
        return Err(TypingError::Registration {
            reason: "too few points on the key-top plane".into(),
        });
    }
    let (mut aa, mut bb): (Vec<f64>, Vec<f64>) = inliers.iter().map(|p| frame.coords(p)).unzip();
    let b = layout.bounds();
    let margin = 40.0;
    let range = [
        percentile(&mut aa, 0.01) - margin,
        percentile(&mut aa, 0.99) + margin,
        percentile(&mut bb, 0.01) - margin,
        percentile(&mut bb, 0.99) + margin,
    ];
    let gap_depth = if printed { 0.0 } else { params.gap_depth_mm };
    let fine = top_view(
        rgb,
        0,
        geometry,
        &frame,
        range,
        1.0,
        gap_depth,
        params.chroma_threshold,
    );
    let mid = fine.half();
    let coarse = mid.half();
    let levels = [(&coarse, 4.0), (&mid, 2.0), (&fine, 1.0)];
    let templates: Vec<Template> = levels
        .iter()
        .map(|(_, s)| Template::new(layout, *s, printed))
        .collect();
    // Coarse: every angle step, every 4 mm position whose layout centre is in the range.
    let max_a = params.max_angle_deg.to_radians();
    let n_angles = (2.0 * params.max_angle_deg / 2.0).round() as i32;
    let angles: Vec<f64> = (-n_angles / 2..=n_angles / 2)
        .map(|i| f64::from(i) * 2f64.to_radians())
        .filter(|a| a.abs() <= max_a + 1e-9)
        .collect();
    // Placement centres: anywhere the layout's middle part stays on the seen plane.
    let to_px = |v: f64, v0: f64| ((v - v0) / coarse.scale).max(0.0) as usize;
    let (cw, ch) = (coarse.img.width(), coarse.img.height());
    let i_range = (
        to_px(range[0] + b.w * 0.3, coarse.a0).min(cw),
        (to_px(range[1] - b.w * 0.3, coarse.a0) + 1).min(cw),
    );
    let j_range = (
        to_px(range[2] + b.h * 0.3, coarse.b0).min(ch),
        (to_px(range[3] - b.h * 0.3, coarse.b0) + 1).min(ch),
    );
    let mut cands: Vec<(f64, f64, f64, f64)> = angles
        .par_iter()
        .flat_map_iter(|&th| {
            let mut best = Vec::new();
            coarse.scores_coarse(&templates[0], th, i_range, j_range, &mut best);
            best.sort_by(|x, y| y.0.total_cmp(&x.0));
            best.truncate(3);
            best
        })
        .collect();
    cands.sort_by(|x, y| y.0.total_cmp(&x.0));
    cands.truncate(8);
    if cands.is_empty() {
        return Err(TypingError::Registration {
            reason: "the layout does not fit in the visible part of the key-top plane".into(),
        });
    }
    let best = cands
        .par_iter()
        .map(|&c| {
            let c = refine(levels[1].0, &templates[1], c, 0.5f64.to_radians(), 2.0);
            let c = refine(levels[2].0, &templates[2], c, 0.125f64.to_radians(), 0.7);
            refine(levels[2].0, &templates[2], c, 0.03f64.to_radians(), 0.25)
        })
        .reduce(
            || (f64::NEG_INFINITY, 0.0, 0.0, 0.0),
            |x, y| if y.0 > x.0 { y } else { x },
        );
    if !(best.0 > 0.2) {
        return Err(TypingError::Registration {
            reason: format!(
                "no placement of layout {} matches the image (best correlation {:.2}, expected > 0.2)",
                layout.name, best.0
            ),
        });
    }
    let c = (b.u + b.w / 2.0, b.v + b.h / 2.0);
    Ok(KeyboardPose {
        cam_from_keyboard: frame.pose(c, best.1, best.2, best.3),
        printed,
        score: best.0,
    })
}

/// The pose from the layout's four outline corners seen in the left rectified image.
fn pose_from_corners(
    keys: &Plane,
    geometry: &StereoGeometry,
    layout: &Layout,
    corners: [(f64, f64); 4],
    printed: bool,
) -> Result<KeyboardPose, TypingError> {
    let frame = PlaneFrame::new(keys);
    let b = layout.bounds();
    let model = [
        (b.u, b.v),
        (b.u + b.w, b.v),
        (b.u + b.w, b.v + b.h),
        (b.u, b.v + b.h),
    ];
    let mut seen = [(0.0, 0.0); 4];
    for (s, &(x, y)) in seen.iter_mut().zip(&corners) {
        let ray = geometry.ray(x, y);
        let den = keys.normal.dot(&ray);
        if den.abs() < 1e-9 {
            return Err(TypingError::Registration {
                reason: format!("corner ({x}, {y}) looks along the key plane"),
            });
        }
        let t = -keys.d / den;
        if !(t > 0.0) {
            return Err(TypingError::Registration {
                reason: format!("corner ({x}, {y}) is above the horizon of the key plane"),
            });
        }
        *s = frame.coords(&Point3::from(ray * t));
    }
    // 2D Procrustes (rotation + translation) of the model corners onto the seen ones.
    let mc = model
        .iter()
        .fold((0.0, 0.0), |a, m| (a.0 + m.0 / 4.0, a.1 + m.1 / 4.0));
    let sc = seen
        .iter()
        .fold((0.0, 0.0), |a, m| (a.0 + m.0 / 4.0, a.1 + m.1 / 4.0));
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (m, s) in model.iter().zip(&seen) {
        let (mu, mv) = (m.0 - mc.0, m.1 - mc.1);
        let (su, sv) = (s.0 - sc.0, s.1 - sc.1);
        sxx += mu * su + mv * sv;
        sxy += mu * sv - mv * su;
    }
    let theta = sxy.atan2(sxx);
    Ok(KeyboardPose {
        cam_from_keyboard: frame.pose(mc, theta, sc.0, sc.1),
        printed,
        score: f64::NAN,
    })
}

/// Parameters of [`KeyboardDrift`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriftParams {
    /// Frames between two checks (default 15: four times a second at 60 fps, so a move is
    /// followed within half a second with two confirmations; a check that finds nothing
    /// changed costs about 3 ms: `bench typing` on quickstart, 0.19 ms more per frame).
    pub interval_frames: usize,
    /// Largest move found in one search step (mm; default 6, each way along both axes);
    /// a search that ends at its edge steps again from there, up to `max_steps` times.
    pub search_mm: f64,
    /// Search steps per check (default 3: a move of up to 18 mm between two checks).
    pub max_steps: usize,
    /// Smallest move acted on (mm; default 1.5: well inside a key's half width of 9.5 mm, and
    /// above the placement's jitter from frame to frame as hands cover and uncover keys).
    pub min_move_mm: f64,
    /// How much better the moved placement must score than the current one on the same
    /// frame (default 0.05, NCC units). A keyboard moved by a quarter key scores 0.07 less
    /// where it was (simulated quickstart, with the earlier score weighted by the fraction of
    /// samples seen: 0.33 on the keys, 0.26 at 5 mm, below 0 at 10).
    pub min_gain: f64,
    /// How far the current placement's score must have fallen below the score it had when
    /// it was found (default 0.05): the keyboard is no longer where it was. Without this, a
    /// keyboard that did not move but whose score has a second, higher peak a few mm away
    /// once the hands uncover other keys would be "followed" there (measured with the earlier
    /// fraction-weighted score: the simulated numpad 0.29 where registration put it, 0.46 at
    /// 7 mm, in 4 of 8 numpad clips; with it, no move in 43 clips with either score).
    pub min_drop: f64,
    /// Checks in a row that must find the same move (within `min_move_mm`) before the pose
    /// changes (default 2: a hand resting on half the keys for one check moves nothing).
    pub confirmations: usize,
    /// The keyboard is lost — the camera moved, or the keyboard jumped farther than the
    /// search reaches — when, in `confirmations` checks in a row, neither the current
    /// placement nor the best one the search finds around it scores within this much of the
    /// score the placement had when it was found (default 0.2, NCC units): the recogniser
    /// then registers the keyboard anew ([`crate::recognizer::Recognizer`]). Measured on 43
    /// simulated clips of a keyboard that stays put, the current placement's score never fell
    /// more than 0.064 below it (a printed keyboard under the hands); a camera moved 30 mm
    /// nearer, 4° round and 3° steeper dropped it from 0.40 to −0.05, and the best placement
    /// within the search's reach scored 0.16.
    pub lost_drop: f64,
}

impl Default for DriftParams {
    fn default() -> Self {
        Self {
            interval_frames: 15,
            search_mm: 6.0,
            max_steps: 3,
            min_move_mm: 1.5,
            min_gain: 0.05,
            min_drop: 0.05,
            confirmations: 2,
            lost_drop: 0.2,
        }
    }
}

impl DriftParams {
    /// Checks every field.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        let bad = |name: &'static str, got: String, expected: &'static str| {
            Err(TypingError::InvalidParam {
                name,
                got,
                expected,
            })
        };
        if self.interval_frames == 0 {
            return bad("drift interval_frames", "0".into(), "at least 1");
        }
        if !(self.search_mm >= 1.0 && self.search_mm <= 30.0) {
            return bad("drift search_mm", self.search_mm.to_string(), "1–30 mm");
        }
        if self.max_steps == 0 {
            return bad("drift max_steps", "0".into(), "at least 1");
        }
        if !(self.min_move_mm > 0.0 && self.min_move_mm < self.search_mm) {
            return bad(
                "drift min_move_mm",
                self.min_move_mm.to_string(),
                "above 0 and below search_mm",
            );
        }
        if !(self.min_gain >= 0.0 && self.min_gain < 1.0) {
            return bad("drift min_gain", self.min_gain.to_string(), "in [0, 1)");
        }
        if !(self.min_drop >= 0.0 && self.min_drop < 1.0) {
            return bad("drift min_drop", self.min_drop.to_string(), "in [0, 1)");
        }
        if self.confirmations == 0 {
            return bad("drift confirmations", "0".into(), "at least 1");
        }
        if !(self.lost_drop > self.min_drop && self.lost_drop <= 2.0) {
            return bad(
                "drift lost_drop",
                self.lost_drop.to_string(),
                "above min_drop, at most 2",
            );
        }
        Ok(())
    }
}

/// Follows a registered keyboard that slides on the desk: every
/// [`DriftParams::interval_frames`] frames the layout's placement in the key-top plane is
/// searched again around where it was, on that frame's rectified view, and the pose follows
/// when a clearly better placement is found at the same place in
/// [`DriftParams::confirmations`] checks in a row.
///
/// The search is the last two stages of [`register_keyboard`]'s (2 mm, then 1 mm and 0.25 mm
/// around the best); a check that finds the keyboard in place costs about 3 ms (one top view
/// and one score). The plane itself is kept: a keyboard pushed along the desk stays on it,
/// and a camera that moves needs a new registration, which [`Drift::Lost`] asks for (see
/// [`DriftParams::lost_drop`]; the recogniser does it). A placement from
/// the user's corners ([`RegistrationParams::corners`]) has no score to fall from and is
/// never moved.
pub struct KeyboardDrift {
    params: DriftParams,
    frame: PlaneFrame,
    centre: (f64, f64),
    /// The layout's outline corners relative to its centre.
    corners: [(f64, f64); 4],
    half_extent: f64,
    templates: [Template; 2],
    gap_depth: f64,
    chroma: f64,
    printed: bool,
    /// Current placement: (score when found, angle, plane a, plane b).
    placement: (f64, f64, f64, f64),
    pending: Option<((f64, f64, f64, f64), usize)>,
    /// Checks in a row that found the keyboard lost.
    lost: usize,
    since: usize,
    moves: usize,
}

/// Frames after a check that found the keyboard lost until the next one.
const LOST_RECHECK_FRAMES: usize = 3;

/// What a check of [`KeyboardDrift::update`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drift {
    /// The keyboard slid: its new pose.
    Moved(KeyboardPose),
    /// Nothing within the search's reach looks like the keyboard any more (see
    /// [`DriftParams::lost_drop`]): it must be registered again.
    Lost,
}

impl KeyboardDrift {
    /// A tracker for the keyboard `reg` found, typed on `layout`.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn new(
        reg: &Registration,
        layout: &Layout,
        registration: &RegistrationParams,
        params: DriftParams,
    ) -> Result<Self, TypingError> {
        params.validate()?;
        let frame = PlaneFrame::new(&reg.keys);
        let b = layout.bounds();
        let centre = (b.u + b.w / 2.0, b.v + b.h / 2.0);
        let pose = &reg.pose;
        let c = pose.to_camera(centre.0, centre.1, 0.0);
        let (a, bb) = frame.coords(&c);
        let x = pose.to_camera(centre.0 + 1.0, centre.1, 0.0);
        let (xa, xb) = frame.coords(&x);
        let theta = (xb - bb).atan2(xa - a);
        let printed = pose.printed;
        Ok(Self {
            params,
            frame,
            centre,
            corners: [
                (-b.w / 2.0, -b.h / 2.0),
                (b.w / 2.0, -b.h / 2.0),
                (b.w / 2.0, b.h / 2.0),
                (-b.w / 2.0, b.h / 2.0),
            ],
            half_extent: 0.5 * b.w.hypot(b.h),
            templates: [
                Template::new(layout, 2.0, printed),
                Template::new(layout, 1.0, printed),
            ],
            gap_depth: if printed {
                0.0
            } else {
                registration.gap_depth_mm
            },
            chroma: registration.chroma_threshold,
            printed,
            placement: (reg.pose.score, theta, a, bb),
            pending: None,
            lost: 0,
            since: 0,
            moves: 0,
        })
    }

    /// How many times the pose has moved.
    #[must_use]
    pub fn moves(&self) -> usize {
        self.moves
    }

    /// The pose of the current placement.
    #[must_use]
    pub fn pose(&self) -> KeyboardPose {
        let (score, theta, a, b) = self.placement;
        KeyboardPose {
            cam_from_keyboard: self.frame.pose(self.centre, theta, a, b),
            printed: self.printed,
            score,
        }
    }

    /// Counts a frame and, when a check is due, searches `left` (the rectified left view's
    /// rows from `y0` on) for the keyboard. Returns what it found when the keyboard moved or
    /// was lost.
    pub fn update(
        &mut self,
        left: &ImageView<'_, Rgb8>,
        y0: usize,
        geometry: &StereoGeometry,
    ) -> Option<Drift> {
        self.since += 1;
        if self.since < self.params.interval_frames {
            return None;
        }
        self.since = 0;
        let p = self.params;
        let (_, theta, a, b) = self.placement;
        // The layout's outline where it is, and as far around as the search can move it.
        let margin = p.search_mm * p.max_steps as f64 + 8.0;
        let (sn, cs) = theta.sin_cos();
        let mut range = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
        for (du, dv) in self.corners {
            let (ca, cb) = (a + cs * du - sn * dv, b + sn * du + cs * dv);
            range = [
                range[0].min(ca - margin),
                range[1].max(ca + margin),
                range[2].min(cb - margin),
                range[3].max(cb + margin),
            ];
        }
        let fine = top_view(
            left,
            y0,
            geometry,
            &self.frame,
            range,
            1.0,
            self.gap_depth,
            self.chroma,
        );
        let here = fine.score(&self.templates[1], theta, a, b);
        // Too little of the keyboard in view to judge (hands over half of it), or it still
        // looks as it did where it is.
        if !(here.is_finite() && here <= self.placement.0 - p.min_drop) {
            self.pending = None;
            self.lost = 0;
            return None;
        }
        let mid = fine.half();
        // Steps of the 2-mm search (±3 positions of search/3, ±4 angles of 0.25°), each from
        // the last one's best while that lies on the search's edge.
        let dt = p.search_mm / 3.0;
        let mut c = (f64::NEG_INFINITY, theta, a, b);
        for _ in 0..p.max_steps {
            let next = refine(&mid, &self.templates[0], c, 0.25f64.to_radians(), dt);
            let on_edge = (next.2 - c.2).abs() > 2.5 * dt || (next.3 - c.3).abs() > 2.5 * dt;
            c = next;
            if !on_edge {
                break;
            }
        }
        let moved = |q: &(f64, f64, f64, f64), r: &(f64, f64, f64, f64)| {
            (q.2 - r.2).hypot(q.3 - r.3) + self.half_extent * (q.1 - r.1).abs()
        };
        let c = refine(&fine, &self.templates[1], c, 0.125f64.to_radians(), 0.7);
        let c = refine(&fine, &self.templates[1], c, 0.03f64.to_radians(), 0.25);
        // Nothing near scores like the keyboard did: it is elsewhere, or seen from elsewhere.
        let floor = self.placement.0 - p.lost_drop;
        if here < floor && !(c.0 >= floor) {
            self.pending = None;
            self.lost += 1;
            if self.lost >= p.confirmations {
                self.lost = 0;
                return Some(Drift::Lost);
            }
            // Typing is blind while the pose is wrong: confirm within a few frames.
            self.since = p.interval_frames.saturating_sub(LOST_RECHECK_FRAMES);
            return None;
        }
        self.lost = 0;
        if !(c.0 >= here + p.min_gain) || moved(&c, &self.placement) < p.min_move_mm {
            self.pending = None;
            return None;
        }
        let seen = match self.pending {
            Some((q, n)) if moved(&q, &c) < p.min_move_mm => n + 1,
            _ => 1,
        };
        if seen < p.confirmations {
            self.pending = Some((c, seen));
            return None;
        }
        self.pending = None;
        self.placement = c;
        self.moves += 1;
        Some(Drift::Moved(self.pose()))
    }
}

#[cfg(test)]
mod tests {
    //! The plane frame and pose algebra are checked analytically: a placement's pose must map
    //! the layout centre to the placement and keep the frame right-handed with Z into the keys.
    use super::*;

    #[test]
    fn drift_parameters_are_validated() {
        assert!(DriftParams::default().validate().is_ok());
        let cases: [(&str, DriftParams); 7] = [
            (
                "interval_frames",
                DriftParams {
                    interval_frames: 0,
                    ..DriftParams::default()
                },
            ),
            (
                "search_mm",
                DriftParams {
                    search_mm: f64::NAN,
                    ..DriftParams::default()
                },
            ),
            (
                "max_steps",
                DriftParams {
                    max_steps: 0,
                    ..DriftParams::default()
                },
            ),
            (
                "min_move_mm",
                DriftParams {
                    min_move_mm: 7.0,
                    ..DriftParams::default()
                },
            ),
            (
                "min_gain",
                DriftParams {
                    min_gain: -0.1,
                    ..DriftParams::default()
                },
            ),
            (
                "min_drop",
                DriftParams {
                    min_drop: 1.0,
                    ..DriftParams::default()
                },
            ),
            (
                "lost_drop",
                DriftParams {
                    lost_drop: 0.04,
                    ..DriftParams::default()
                },
            ),
        ];
        for (field, p) in cases {
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
    }

    #[test]
    fn plane_frame_pose_is_consistent() {
        let plane = oriented(Plane {
            normal: Vector3::new(0.0, -0.5736, -0.8192).normalize(),
            d: 400.0,
        });
        let f = PlaneFrame::new(&plane);
        let pose = KeyboardPose {
            cam_from_keyboard: f.pose((180.0, 70.0), 0.1, 12.0, -30.0),
            printed: false,
            score: 0.0,
        };
        let r = pose.cam_from_keyboard.rotation;
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let c = pose.to_camera(180.0, 70.0, 0.0);
        let (a, b) = f.coords(&c);
        assert!((a - 12.0).abs() < 1e-9 && (b + 30.0).abs() < 1e-9);
        assert!(plane.signed_distance(&c).abs() < 1e-9);
        let up = pose.to_camera(180.0, 70.0, 10.0);
        assert!((plane.signed_distance(&up) - 10.0).abs() < 1e-9);
        let k = pose.to_keyboard(&up);
        assert!((k[0] - 180.0).abs() < 1e-9 && (k[1] - 70.0).abs() < 1e-9);
        assert!((k[2] - 10.0).abs() < 1e-9);
    }
}
