//! The ray tracer: both views of the scene with each camera's lens distortion (every sample's
//! ray is the undistorted direction of its distorted pixel position, precomputed once per rig),
//! `spp` samples per pixel on a fixed pattern, motion blur from samples spread over the shutter
//! time, Lambert + Blinn–Phong shading with soft shadows of the hands, then the sensor
//! (exposure, shot and read noise, gamma, optional JPEG round trip).
//!
//! Determinism: every pixel depends only on the scene, its own coordinates, the frame index and
//! the seed (noise is a hash of those), and rows are rendered in fixed bands with rayon, so the
//! output is identical for any thread count.

use rayon::prelude::*;
use stereotype_core::{Image, Rgb8};

use crate::camera::Camera;
use crate::math::{M3, V3, v3};
use crate::rng::hash_uniform2;
use crate::scenario::Scenario;
use crate::scene::{DynScene, Hit, Mat, Rgb, StaticScene, desk_pattern};

/// Rows per rayon task: 8 rows of 640 px × 4 spp is about 20 k rays, enough to amortise
/// scheduling, and small enough to balance 2–16 threads on 480 rows.
pub(crate) const ROWS_PER_BAND: usize = 8;

/// Entries of the gamma table (indexed by √linear: the darkest step is 1/LUT_N² linear).
const LUT_N: usize = 4096;

/// One view to render: where rays start and which direction each sample goes.
#[derive(Clone, Debug)]
pub struct View {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Camera centre in the keyboard frame.
    pub origin: V3,
    /// `spp` unit directions per pixel (keyboard frame), row-major, as f32 to halve memory.
    pub(crate) dirs: Vec<[f32; 3]>,
    /// Pixel-centre directions (for depth).
    centre_dirs: Vec<[f32; 3]>,
    /// Rotation keyboard → this camera (for depth along its optical axis).
    cam_from_kb: M3,
    pub(crate) spp: usize,
}

/// Sub-pixel offsets of sample `i` of `n` (a 2×2 grid for 4, an R2 low-discrepancy lattice
/// otherwise), in [-0.5, 0.5)².
#[must_use]
pub fn sample_offset(i: usize, n: usize) -> (f64, f64) {
    match n {
        1 => (0.0, 0.0),
        4 => ([-0.25, 0.25, -0.25, 0.25][i], [-0.25, -0.25, 0.25, 0.25][i]),
        _ => {
            let g = 1.324_717_957_244_746; // plastic number
            let a = ((i as f64 + 0.5) / g).fract() - 0.5;
            let b = ((i as f64 + 0.5) / (g * g)).fract() - 0.5;
            (a, b)
        }
    }
}

impl View {
    /// A view through a distorted camera: `kb_from_cam` rotation and centre in the keyboard frame.
    #[must_use]
    pub fn distorted(cam: &Camera, kb_from_cam: M3, origin: V3, spp: usize) -> View {
        View::build(cam.width, cam.height, kb_from_cam, origin, spp, |u, v| {
            cam.unproject(u, v).map(|(x, y)| v3(x, y, 1.0))
        })
    }

    /// A pinhole view (no distortion) with focal `f` and principal point `(cx, cy)`.
    #[must_use]
    pub fn pinhole(
        width: usize,
        height: usize,
        f: f64,
        cx: f64,
        cy: f64,
        kb_from_cam: M3,
        origin: V3,
        spp: usize,
    ) -> View {
        View::build(width, height, kb_from_cam, origin, spp, |u, v| {
            Some(v3((u - cx) / f, (v - cy) / f, 1.0))
        })
    }

    fn build(
        width: usize,
        height: usize,
        kb_from_cam: M3,
        origin: V3,
        spp: usize,
        ray: impl Fn(f64, f64) -> Option<V3> + Sync,
    ) -> View {
        let to_f32 = |d: Option<V3>| -> [f32; 3] {
            match d {
                Some(d) => {
                    let k = (kb_from_cam * d).normalized();
                    [k.x as f32, k.y as f32, k.z as f32]
                }
                None => [0.0, 0.0, 0.0],
            }
        };
        let dirs: Vec<[f32; 3]> = (0..height)
            .into_par_iter()
            .flat_map_iter(|y| {
                let ray = &ray;
                (0..width).flat_map(move |x| {
                    (0..spp).map(move |s| {
                        let (ox, oy) = sample_offset(s, spp);
                        to_f32(ray(x as f64 + ox, y as f64 + oy))
                    })
                })
            })
            .collect();
        let centre_dirs: Vec<[f32; 3]> = (0..height)
            .into_par_iter()
            .flat_map_iter(|y| {
                let ray = &ray;
                (0..width).map(move |x| to_f32(ray(x as f64, y as f64)))
            })
            .collect();
        View {
            width,
            height,
            origin,
            dirs,
            centre_dirs,
            cam_from_kb: kb_from_cam.transpose(),
            spp,
        }
    }
}

/// Light and sensor settings, resolved from the scenario.
#[derive(Clone, Debug)]
pub struct Shading {
    pub(crate) intensity: f32,
    pub(crate) ambient: f32,
    drift: f32,
    pub(crate) exposure: f32,
    read_noise: f32,
    shot_noise: f32,
    pub(crate) jpeg: u8,
    /// Gamma encoding table indexed by √linear (fine steps in the dark, where gamma is steep).
    lut: Vec<u8>,
    /// Light directions for the soft shadows, one per sample slot.
    pub(crate) disc: Vec<V3>,
    /// Seconds of shutter opening (motion blur span) and instants sampled in it.
    pub shutter_s: f64,
    /// Distinct instants per frame.
    pub time_samples: usize,
    seed: u64,
    clip_s: f64,
}

impl Shading {
    /// From the scenario.
    #[must_use]
    pub fn new(sc: &Scenario, clip_s: f64) -> Shading {
        let l = &sc.lighting;
        let (el, az) = (l.elevation_deg.to_radians(), l.azimuth_deg.to_radians());
        // Toward the light: up is −Z; azimuth 0 = far side (−Y), 90° = right (+X).
        let light = v3(az.sin() * el.cos(), -az.cos() * el.cos(), -el.sin()).normalized();
        let helper = if light.x.abs() < 0.9 {
            v3(1.0, 0.0, 0.0)
        } else {
            v3(0.0, 1.0, 0.0)
        };
        let l_u = light.cross(helper).normalized();
        let l_v = light.cross(l_u);
        let s = &sc.sensor;
        Shading {
            intensity: l.intensity as f32,
            ambient: l.ambient as f32,
            drift: l.drift as f32,
            exposure: l.exposure as f32,
            read_noise: (s.read_noise / 255.0) as f32,
            shot_noise: (s.shot_noise / 255.0) as f32,
            jpeg: s.jpeg_quality,
            lut: (0..=LUT_N)
                .map(|i| {
                    let lin = (i as f64 / LUT_N as f64).powi(2);
                    (lin.powf(1.0 / s.gamma) * 255.0 + 0.5) as u8
                })
                .collect(),
            disc: (0..16)
                .map(|i| {
                    // A Vogel (golden-angle) spiral over the light's disc.
                    let ang = i as f64 * 2.399_963;
                    let rad = ((i as f64 + 0.5) / 16.0).sqrt() * l.softness_deg.to_radians().tan();
                    (light + l_u * (rad * ang.cos()) + l_v * (rad * ang.sin())).normalized()
                })
                .collect(),
            shutter_s: s.shutter / sc.rig.fps,
            time_samples: s.time_samples,
            seed: sc.seed,
            clip_s: clip_s.max(1e-3),
        }
    }

    /// The light level multiplier at time `t` (a slow drift over the clip).
    #[must_use]
    pub fn drift_at(&self, t: f64) -> f32 {
        1.0 + self.drift * ((t / self.clip_s * std::f64::consts::TAU).sin() as f32)
    }

    /// Gamma-encodes a linear value in [0, 1] to 8 bits.
    #[inline]
    fn encode(&self, v: f32) -> u8 {
        self.lut[(v.sqrt() * LUT_N as f32 + 0.5) as usize]
    }

    /// A copy without noise, blur or JPEG (for ground-truth renderings and tests).
    #[must_use]
    pub fn clean(&self) -> Shading {
        Shading {
            read_noise: 0.0,
            shot_noise: 0.0,
            jpeg: 0,
            time_samples: 1,
            shutter_s: 0.0,
            drift: 0.0,
            ..self.clone()
        }
    }
}

/// The scene states of one frame: one per time sample, in sample order.
pub struct FrameScene<'a> {
    /// Static scene.
    pub world: &'a StaticScene,
    /// Dynamic scene per time sample.
    pub states: &'a [DynScene],
    /// Frame time (centre of the exposure) in seconds.
    pub t: f64,
    /// Frame index (for noise).
    pub index: u64,
}

pub(crate) fn shade(
    world: &StaticScene,
    dy: &DynScene,
    sh: &Shading,
    o: V3,
    d: V3,
    sample: usize,
    spp: usize,
) -> (Rgb, f64) {
    let Some(hit) = world.trace(dy, o, d, 1e7) else {
        return (SKY, f64::NAN);
    };
    (shade_hit(world, dy, sh, o, d, &hit, sample, spp), hit.t)
}

/// The colour of rays that hit nothing.
pub(crate) const SKY: Rgb = [0.05, 0.05, 0.06];

/// What a surface point looks like before lighting: albedo, gloss and wrap (the light that
/// wraps around a curved surface, skin's subsurface look); `None` for emissive markers.
pub(crate) fn surface(world: &StaticScene, p: V3, mat: Mat) -> Option<(Rgb, f32, f32)> {
    Some(match mat {
        Mat::Marker => return None,
        Mat::Desk => {
            let g = desk_pattern(world.seed, p.x, p.y, world.desk_scale);
            let k = 1.0 + world.desk_texture * g;
            let mut c = world.desk_color.map(|v| v * k);
            if world.printed
                && p.x > world.case[0]
                && p.x < world.case[1]
                && p.y > world.case[2]
                && p.y < world.case[3]
            {
                // Paper, key outlines and legends.
                c = world.case_color;
                let mut ids = [0u32; 64];
                let m = world.cells(p.x, p.x, p.y, p.y, &mut ids);
                for &bi in &ids[..m] {
                    let bx = &world.boxes[bi as usize];
                    if p.x >= bx.u0 && p.x < bx.u1 && p.y >= bx.v0 && p.y < bx.v1 {
                        let edge = (p.x - bx.u0)
                            .min(bx.u1 - p.x)
                            .min(p.y - bx.v0)
                            .min(bx.v1 - p.y);
                        c = if edge < 0.5 || world.legend_at(bx.key, p.x, p.y) {
                            world.legend_color
                        } else {
                            world.cap_color
                        };
                    }
                }
            }
            (c, 0.0, 0.0)
        }
        Mat::Case => (world.case_color, 0.1, 0.0),
        Mat::Cap(k, top) => {
            let c = if top && world.legend_at(k, p.x, p.y) {
                world.legend_color
            } else {
                world.cap_color
            };
            (c, world.gloss, 0.0)
        }
        Mat::Skin => (world.skin, 0.08, 0.35),
    })
}

/// The light direction of sample `sample` of `spp`.
///
/// Soft shadow: the samples of a pixel aim at points spread over the light's disc. The choice
/// depends on the sample index only, so both views see the same penumbra (no dithering that
/// would differ between the cameras and bias stereo matching).
#[inline]
pub(crate) fn light_dir(sh: &Shading, sample: usize, spp: usize) -> V3 {
    let slot = (sample * sh.disc.len() / spp.max(1)) % sh.disc.len();
    sh.disc[slot]
}

/// The unshadowed diffuse factor `max((n·l + wrap) / (1 + wrap), 0)` (f32) and whether the
/// point can be lit at all (`n·l > −wrap`).
#[inline]
pub(crate) fn diffuse_term(n: V3, l: V3, wrap: f32) -> (f32, bool) {
    let ndl = n.dot(l) as f32;
    (((ndl + wrap) / (1.0 + wrap)).max(0.0), ndl > -wrap)
}

/// The Blinn–Phong highlight of a lit point seen along `d`.
#[inline]
pub(crate) fn specular(sh: &Shading, n: V3, l: V3, d: V3, gloss: f32) -> f32 {
    let h = (l - d).normalized();
    (n.dot(h).max(0.0) as f32).powi(40) * gloss * sh.intensity
}

/// The lit colour from the terms above; `spec` is added only when lit and glossy.
#[inline]
pub(crate) fn combine(sh: &Shading, albedo: Rgb, dmax: f32, spec: Option<f32>, lit: bool) -> Rgb {
    let lit = if lit { 1.0 } else { 0.0 };
    let diffuse = dmax * lit;
    let mut c = albedo.map(|a| a * (sh.ambient + sh.intensity * diffuse));
    if let Some(s) = spec
        && lit > 0.0
    {
        c = c.map(|v| v + s);
    }
    c
}

/// The colour of a ray `o + t·d` that hit `hit`, with its shadow ray toward the light.
#[allow(clippy::too_many_arguments)]
pub(crate) fn shade_hit(
    world: &StaticScene,
    dy: &DynScene,
    sh: &Shading,
    o: V3,
    d: V3,
    hit: &Hit,
    sample: usize,
    spp: usize,
) -> Rgb {
    shade_hit_in(world, dy, sh, o, d, hit, sample, spp, None)
}

/// As [`shade_hit`], the shadow ray testing only the capsules in `shadow_masks` (see
/// [`StaticScene::occluded_in`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn shade_hit_in(
    world: &StaticScene,
    dy: &DynScene,
    sh: &Shading,
    o: V3,
    d: V3,
    hit: &Hit,
    sample: usize,
    spp: usize,
    shadow_masks: Option<&[u32]>,
) -> Rgb {
    let p = o + d * hit.t;
    let n = hit.n;
    let Some((albedo, gloss, wrap)) = surface(world, p, hit.mat) else {
        return [4.0, 4.0, 4.0];
    };
    let l = light_dir(sh, sample, spp);
    let (dmax, can_lit) = diffuse_term(n, l, wrap);
    let lit = can_lit && !world.occluded_in(dy, p + n * 0.05, l, shadow_masks);
    let spec = (gloss > 0.0 && lit).then(|| specular(sh, n, l, d, gloss));
    combine(sh, albedo, dmax, spec, lit)
}

/// Renders one view of a frame into `out` (RGB8).
pub fn render_view(
    view: &View,
    fs: &FrameScene<'_>,
    sh: &Shading,
    cam_id: u64,
    out: &mut Image<Rgb8>,
) {
    let (w, spp) = (view.width, view.spp);
    let nts = fs.states.len().max(1);
    let drift = sh.drift_at(fs.t) * sh.exposure;
    let key0 = noise_key(sh, fs.index, cam_id);
    out.par_row_bands_mut(ROWS_PER_BAND)
        .for_each(|(y0, mut band)| {
            for by in 0..band.height() {
                let y = y0 + by;
                let row = band.row_mut(by);
                for (x, px) in row.iter_mut().enumerate() {
                    let pkey = key0 ^ ((y * w + x) as u64).wrapping_mul(0x9E37_79B9);
                    let mut acc = [0.0f32; 3];
                    let base = (y * w + x) * spp;
                    for s in 0..spp {
                        let [dx, dy_, dz] = view.dirs[base + s];
                        if dx == 0.0 && dy_ == 0.0 && dz == 0.0 {
                            continue;
                        }
                        let d = v3(f64::from(dx), f64::from(dy_), f64::from(dz));
                        let (c, _) =
                            shade(fs.world, &fs.states[s % nts], sh, view.origin, d, s, spp);
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                    }
                    *px = sensor(sh, acc, spp, drift, pkey);
                }
            }
        });
    if sh.jpeg > 0 {
        jpeg_round_trip(out, sh.jpeg);
    }
}

/// The noise key of frame `index` in camera `cam_id`; pixel `i` (row-major) uses
/// `key0 ^ i·0x9E3779B9`.
#[inline]
pub(crate) fn noise_key(sh: &Shading, index: u64, cam_id: u64) -> u64 {
    crate::rng::mix(sh.seed ^ index.wrapping_mul(0x1000_0001) ^ cam_id.wrapping_mul(0x5151_5151))
}

/// The sensor: mean of the `spp` samples' sum `acc`, light drift and exposure, shot and read
/// noise from the pixel's hash key, then gamma to 8 bits.
#[inline]
pub(crate) fn sensor(sh: &Shading, acc: Rgb, spp: usize, drift: f32, pkey: u64) -> Rgb8 {
    let inv = 1.0 / spp as f32;
    let mut o = [0u8; 3];
    for k in 0..3 {
        let lin = acc[k] * inv * drift;
        let (u1, u2) = hash_uniform2(pkey.wrapping_add(k as u64 * 0x632B_E59B));
        let g = gauss(u1, u2);
        let sigma = (sh.read_noise * sh.read_noise
            + sh.shot_noise * sh.shot_noise * lin.clamp(0.0, 1.0))
        .sqrt();
        let v = (lin + sigma * g).clamp(0.0, 1.0);
        o[k] = sh.encode(v);
    }
    o
}

/// The depth along the optical axis of every pixel-centre ray of `view` in the scene `state`
/// (mm, NaN where nothing is hit).
pub fn render_depth(view: &View, world: &StaticScene, state: &DynScene, out: &mut Image<f32>) {
    let w = view.width;
    let cam_z = view.cam_from_kb.row(2);
    out.par_row_bands_mut(ROWS_PER_BAND)
        .for_each(|(y0, mut band)| {
            for by in 0..band.height() {
                let y = y0 + by;
                for (x, v) in band.row_mut(by).iter_mut().enumerate() {
                    let [dx, dy_, dz] = view.centre_dirs[y * w + x];
                    let d = v3(f64::from(dx), f64::from(dy_), f64::from(dz));
                    *v = match world.trace(state, view.origin, d, 1e7) {
                        Some(h) if d.norm() > 0.5 => (d * h.t).dot(cam_z) as f32,
                        _ => f32::NAN,
                    };
                }
            }
        });
}

/// Box–Muller from two uniforms.
#[inline]
fn gauss(u1: f32, u2: f32) -> f32 {
    (-2.0 * u1.max(1e-7).ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

pub(crate) fn jpeg_round_trip(img: &mut Image<Rgb8>, quality: u8) {
    use image::ImageEncoder;
    let (w, h) = (img.width(), img.height());
    let mut raw = Vec::with_capacity(w * h * 3);
    for r in img.rows() {
        for p in r {
            raw.extend_from_slice(p);
        }
    }
    let mut buf = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality.clamp(1, 100));
    if enc
        .write_image(&raw, w as u32, h as u32, image::ExtendedColorType::Rgb8)
        .is_err()
    {
        return;
    }
    if let Ok(dec) = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg) {
        let rgb = dec.to_rgb8();
        for (y, row) in img.rows_mut().enumerate() {
            for (x, p) in row.iter_mut().enumerate() {
                *p = rgb.get_pixel(x as u32, y as u32).0;
            }
        }
    }
}

/// Whether the straight ray from `origin` to the fingertip centre `tip` (radius `radius`, on
/// the distal phalanx from `dip`) meets nothing before the fingertip's own surface: the first
/// hit is either no closer than `|tip − origin| − radius` or on the distal phalanx itself.
#[must_use]
pub fn visible(
    world: &StaticScene,
    dy: &DynScene,
    origin: V3,
    tip: V3,
    dip: V3,
    radius: f64,
) -> bool {
    let v = tip - origin;
    let dist = v.norm();
    let d = v * (1.0 / dist);
    match world.trace(dy, origin, d, dist) {
        Some(h) => {
            if h.t >= dist - radius - 0.05 {
                return true;
            }
            let p = origin + d * h.t;
            let ba = tip - dip;
            let x = ((p - dip).dot(ba) / ba.dot(ba).max(1e-12)).clamp(0.0, 1.0);
            (p - (dip + ba * x)).norm() <= radius + 0.01
        }
        None => true,
    }
}
