//! The world the renderer traces: the desk plane, the keyboard case, key caps (boxes in a 1u
//! grid), legends (8×8 bitmap glyphs mapped onto the caps), hands (capsules with a bounding
//! sphere per hand) and optional marker spheres. Keyboard frame: X = u, Y = v, Z down, mm; key
//! tops at Z = 0 when up, at Z = depth when pressed.

use stereotype_core::Image;
use stereotype_layout::{Layout, RectMm, UNIT_MM};

use crate::hand::{Capsule, HandPose};
use crate::math::{V3, v3};
use crate::scenario::Scenario;

/// A linear-light RGB colour.
pub type Rgb = [f32; 3];

/// sRGB 8-bit → linear.
#[must_use]
pub fn linear(c: [u8; 3]) -> Rgb {
    c.map(|v| {
        let x = f32::from(v) / 255.0;
        if x <= 0.04045 {
            x / 12.92
        } else {
            ((x + 0.055) / 1.055).powf(2.4)
        }
    })
}

/// One key cap box (a key with two rectangles has two).
#[derive(Clone, Debug)]
pub(crate) struct CapBox {
    pub(crate) key: usize,
    pub(crate) u0: f64,
    pub(crate) u1: f64,
    pub(crate) v0: f64,
    pub(crate) v1: f64,
}

/// A legend bitmap placed on a key top.
#[derive(Clone, Debug)]
pub(crate) struct Legend {
    pub(crate) mask: Image<u8>,
    pub(crate) u0: f64,
    pub(crate) v0: f64,
    /// Millimetres per font pixel.
    pub(crate) px: f64,
}

/// The static part of the scene.
#[derive(Clone, Debug)]
pub struct StaticScene {
    pub(crate) boxes: Vec<CapBox>,
    pub(crate) legends: Vec<Option<Legend>>,
    grid: Vec<Vec<u32>>,
    grid_u0: f64,
    grid_v0: f64,
    grid_nu: usize,
    grid_nv: usize,
    /// Z of the case top (bottom of the caps).
    pub(crate) case_top: f64,
    /// Z of the desk surface.
    pub(crate) desk_z: f64,
    /// Case box in u, v.
    pub(crate) case: [f64; 4],
    pub(crate) printed: bool,
    pub(crate) cap_color: Rgb,
    pub(crate) legend_color: Rgb,
    pub(crate) case_color: Rgb,
    pub(crate) desk_color: Rgb,
    pub(crate) desk_texture: f32,
    pub(crate) desk_scale: f64,
    pub(crate) skin: Rgb,
    pub(crate) gloss: f32,
    pub(crate) seed: u64,
}

/// A group of capsules with a bounding sphere (one digit, the palm, the forearm).
#[derive(Clone, Debug)]
pub(crate) struct Group {
    pub(crate) c: V3,
    pub(crate) r: f64,
    pub(crate) caps: Vec<Capsule>,
}

impl Group {
    fn new(caps: Vec<Capsule>) -> Group {
        let (c, r) = bound(&caps);
        Group { c, r, caps }
    }
}

fn bound(caps: &[Capsule]) -> (V3, f64) {
    let mut c = V3::default();
    for k in caps {
        c = c + (k.a + k.b) * 0.5;
    }
    c = c * (1.0 / caps.len().max(1) as f64);
    let r = caps
        .iter()
        .map(|k| (k.a - c).norm().max((k.b - c).norm()) + k.r)
        .fold(0.0, f64::max);
    (c, r)
}

/// A hand: a bounding sphere over its digit and palm groups, and its forearm apart (the forearm
/// is long; inside the hand's sphere it would make the sphere cover half the image).
#[derive(Clone, Debug)]
pub(crate) struct HandGeom {
    pub(crate) c: V3,
    pub(crate) r: f64,
    pub(crate) groups: Vec<Group>,
}

/// The moving part of the scene at one instant.
#[derive(Clone, Debug, Default)]
pub struct DynScene {
    /// Depth of every key (mm, indexed like the layout).
    pub key_depth: Vec<f64>,
    /// Hands (digits and palm) and forearms.
    pub(crate) hands: Vec<HandGeom>,
    /// Emissive marker spheres (centre, radius) for tests.
    pub markers: Vec<(V3, f64)>,
}

impl DynScene {
    /// A dynamic scene from key depths and hand poses.
    #[must_use]
    pub fn new(key_depth: Vec<f64>, hands: &[HandPose]) -> DynScene {
        let mut out = Vec::new();
        for h in hands {
            // HandPose lists 15 phalanges (3 per digit), then the palm capsules, the forearm last.
            let caps = &h.capsules;
            let n = caps.len();
            let mut groups: Vec<Group> = caps[..15.min(n)]
                .chunks(3)
                .map(|c| Group::new(c.to_vec()))
                .collect();
            if n > 16 {
                groups.push(Group::new(caps[15..n - 1].to_vec()));
            }
            let all: Vec<Capsule> = groups.iter().flat_map(|g| g.caps.iter().copied()).collect();
            let (c, r) = bound(&all);
            out.push(HandGeom { c, r, groups });
            if n > 15 {
                let fore = Group::new(vec![caps[n - 1]]);
                out.push(HandGeom {
                    c: fore.c,
                    r: fore.r,
                    groups: vec![fore],
                });
            }
        }
        DynScene {
            key_depth,
            hands: out,
            markers: Vec::new(),
        }
    }
}

/// Whether the ray may hit the sphere `(c, r)` before `tmax`.
#[inline]
fn sphere_maybe(o: V3, d: V3, c: V3, r: f64, tmax: f64) -> bool {
    let oc = o - c;
    let b = d.dot(oc);
    let h = b * b - (oc.dot(oc) - r * r);
    h >= 0.0 && -b - h.sqrt() < tmax && -b + h.sqrt() > 0.0
}

impl StaticScene {
    /// Builds the static scene for a layout.
    #[must_use]
    pub fn new(sc: &Scenario, layout: &Layout) -> StaticScene {
        let kb = &sc.keyboard;
        let gap = if kb.printed { 0.8 } else { kb.cap_gap_mm } * 0.5;
        let mut boxes = Vec::new();
        let mut legends = Vec::new();
        for (i, k) in layout.keys().iter().enumerate() {
            for r in std::iter::once(k.rect).chain(k.rect2) {
                boxes.push(CapBox {
                    key: i,
                    u0: r.u + gap,
                    u1: r.u + r.w - gap,
                    v0: r.v + gap,
                    v1: r.v + r.h - gap,
                });
            }
            legends.push(if kb.legends {
                legend_for(k, k.rect, gap)
            } else {
                None
            });
        }
        let b = layout.bounds();
        let grid_u0 = b.u;
        let grid_v0 = b.v;
        let grid_nu = ((b.w / UNIT_MM).ceil() as usize).max(1);
        let grid_nv = ((b.h / UNIT_MM).ceil() as usize).max(1);
        let mut grid = vec![Vec::new(); grid_nu * grid_nv];
        for (bi, bx) in boxes.iter().enumerate() {
            let cu0 = (((bx.u0 - grid_u0) / UNIT_MM).floor().max(0.0) as usize).min(grid_nu - 1);
            let cu1 = (((bx.u1 - grid_u0) / UNIT_MM).floor().max(0.0) as usize).min(grid_nu - 1);
            let cv0 = (((bx.v0 - grid_v0) / UNIT_MM).floor().max(0.0) as usize).min(grid_nv - 1);
            let cv1 = (((bx.v1 - grid_v0) / UNIT_MM).floor().max(0.0) as usize).min(grid_nv - 1);
            for cv in cv0..=cv1 {
                for cu in cu0..=cu1 {
                    grid[cv * grid_nu + cu].push(bi as u32);
                }
            }
        }
        let (case_top, desk_z) = if kb.printed {
            (0.0, 0.0)
        } else {
            (kb.cap_height_mm, kb.cap_height_mm + kb.case_height_mm)
        };
        let margin = if kb.printed { 12.0 } else { 9.0 };
        StaticScene {
            boxes,
            legends,
            grid,
            grid_u0,
            grid_v0,
            grid_nu,
            grid_nv,
            case_top,
            desk_z,
            case: [
                b.u - margin,
                b.u + b.w + margin,
                b.v - margin,
                b.v + b.h + margin,
            ],
            printed: kb.printed,
            cap_color: linear(kb.cap_color),
            legend_color: linear(kb.legend_color),
            case_color: linear(kb.case_color),
            desk_color: linear(sc.desk.color),
            desk_texture: sc.desk.texture as f32,
            desk_scale: sc.desk.texture_scale_mm,
            skin: linear(sc.typist.skin_color),
            gloss: kb.gloss as f32,
            seed: sc.seed,
        }
    }

    /// Cap boxes whose grid cells the (u, v) box touches, written into `out`.
    pub(crate) fn cells(&self, ua: f64, ub: f64, va: f64, vb: f64, out: &mut [u32; 64]) -> usize {
        let cell = |x: f64, x0: f64, n: usize| -> Option<usize> {
            let c = ((x - x0) / UNIT_MM).floor();
            if c < -0.5 {
                Some(0)
            } else {
                Some((c as usize).min(n - 1))
            }
        };
        let b_u1 = self.grid_u0 + self.grid_nu as f64 * UNIT_MM;
        let b_v1 = self.grid_v0 + self.grid_nv as f64 * UNIT_MM;
        if ub < self.grid_u0 || ua > b_u1 || vb < self.grid_v0 || va > b_v1 {
            return 0;
        }
        let (Some(cu0), Some(cu1), Some(cv0), Some(cv1)) = (
            cell(ua, self.grid_u0, self.grid_nu),
            cell(ub, self.grid_u0, self.grid_nu),
            cell(va, self.grid_v0, self.grid_nv),
            cell(vb, self.grid_v0, self.grid_nv),
        ) else {
            return 0;
        };
        let mut n = 0;
        for cv in cv0..=cv1 {
            for cu in cu0..=cu1 {
                for &b in &self.grid[cv * self.grid_nu + cu] {
                    if n < out.len() && !out[..n].contains(&b) {
                        out[n] = b;
                        n += 1;
                    }
                }
            }
        }
        n
    }

    /// Whether the legend of key `key` covers (u, v).
    pub(crate) fn legend_at(&self, key: usize, u: f64, v: f64) -> bool {
        let Some(Some(l)) = self.legends.get(key) else {
            return false;
        };
        let x = (u - l.u0) / l.px;
        let y = (v - l.v0) / l.px;
        if x < 0.0 || y < 0.0 {
            return false;
        }
        l.mask.get(x as usize, y as usize).is_some_and(|&m| m != 0)
    }
}

fn legend_for(k: &stereotype_layout::Key, r: RectMm, gap: f64) -> Option<Legend> {
    let lower = k.label.chars().all(|c| c.is_lowercase());
    let lines: Vec<String> = match &k.shifted {
        Some(s) if lower => vec![s.clone()],
        Some(s) => vec![s.clone(), k.label.clone()],
        None if k.code == "Space" => return None,
        None => vec![k.label.clone()],
    };
    let n = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    if n == 0 {
        return None;
    }
    let w = n * 8;
    let h = lines.len() * 10;
    let mut mask = Image::<u8>::new(w, h);
    for (i, l) in lines.iter().enumerate() {
        stereotype_core::draw::text(&mut mask.view_mut(), (0, (i * 10) as i64), l, 1, 255);
    }
    let avail = (r.w - 2.0 * gap - 5.0).max(2.0);
    let px = (0.55f64)
        .min(avail / w as f64)
        .min((r.h - 2.0 * gap - 5.0).max(2.0) / h as f64);
    Some(Legend {
        mask,
        u0: r.u + gap + 2.5,
        v0: r.v + gap + 2.5,
        px,
    })
}

/// A point `(u, v)` on the desk: the value-noise grain of a light wood, in [−1, 1].
pub(crate) fn desk_pattern(seed: u64, u: f64, v: f64, scale: f64) -> f32 {
    let n1 = value_noise(seed, u / scale, v / (scale * 4.0));
    let n2 = value_noise(seed ^ 0x55, u / (scale * 0.35), v / (scale * 0.35));
    let grain = wave(u / scale * 1.05 + n1 * 1.5);
    (0.5 * grain + 0.3 * n1 + 0.4 * n2).clamp(-1.0, 1.0) as f32
}

/// A continuous periodic wave of period 1 in [−1, 1] (a cheap stand-in for `sin(2πx)`; the grain
/// needs no accuracy, and `sin` was 8 % of the frame time).
#[inline]
fn wave(x: f64) -> f64 {
    let h = (2.0 * x).floor();
    let t = 2.0 * x - h; // position in the half period, [0, 1)
    let s = 4.0 * t * (1.0 - t); // 0 → 1 → 0
    let s = s * (2.0 - s); // rounder crest
    if (h as i64).rem_euclid(2) == 0 { s } else { -s }
}

fn lattice(seed: u64, x: i64, y: i64) -> f64 {
    let h = crate::rng::mix(
        seed ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
    );
    (h >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = lattice(seed, ix, iy);
    let b = lattice(seed, ix + 1, iy);
    let c = lattice(seed, ix, iy + 1);
    let d = lattice(seed, ix + 1, iy + 1);
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

/// The nearest hit of a ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    pub(crate) t: f64,
    pub(crate) n: V3,
    pub(crate) mat: Mat,
}

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Mat {
    Desk,
    Case,
    /// Key cap (key index), and whether the top face was hit.
    Cap(usize, bool),
    Skin,
    Marker,
}

#[inline]
fn slab(o: f64, d: f64, lo: f64, hi: f64) -> (f64, f64) {
    let inv = 1.0 / d;
    let (a, b) = ((lo - o) * inv, (hi - o) * inv);
    if a < b { (a, b) } else { (b, a) }
}

/// Ray–box intersection: entry t and normal of the entry face.
#[inline]
fn ray_box(o: V3, d: V3, lo: V3, hi: V3, tmax: f64) -> Option<(f64, V3)> {
    let (ax0, ax1) = slab(o.x, d.x, lo.x, hi.x);
    let (ay0, ay1) = slab(o.y, d.y, lo.y, hi.y);
    let (az0, az1) = slab(o.z, d.z, lo.z, hi.z);
    let t0 = ax0.max(ay0).max(az0);
    let t1 = ax1.min(ay1).min(az1);
    if t0 > t1 || t0 <= 1e-6 || t0 >= tmax {
        return None;
    }
    let n = if t0 == az0 {
        v3(0.0, 0.0, -d.z.signum())
    } else if t0 == ax0 {
        v3(-d.x.signum(), 0.0, 0.0)
    } else {
        v3(0.0, -d.y.signum(), 0.0)
    };
    Some((t0, n))
}

/// Ray–capsule intersection: the nearest positive t over the cylinder and both end spheres
/// (after Íñigo Quílez's capsule formulation).
#[inline]
pub(crate) fn capsule_hit(o: V3, d: V3, c: &Capsule) -> Option<f64> {
    let ba = c.b - c.a;
    let oa = o - c.a;
    let baba = ba.dot(ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(oa);
    let rdoa = d.dot(oa);
    let oaoa = oa.dot(oa);
    let r2 = c.r * c.r;
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let cc = baba * oaoa - baoa * baoa - r2 * baba;
    let h = b * b - a * cc;
    if h < 0.0 {
        return None;
    }
    let mut best = f64::INFINITY;
    if a > 1e-12 {
        let t = (-b - h.sqrt()) / a;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba && t > 1e-6 {
            best = t;
        }
    }
    for p in [c.a, c.b] {
        let oc = o - p;
        let b2 = d.dot(oc);
        let c2 = oc.dot(oc) - r2;
        let h2 = b2 * b2 - c2;
        if h2 >= 0.0 {
            let t = -b2 - h2.sqrt();
            if t > 1e-6 && t < best {
                best = t;
            }
        }
    }
    best.is_finite().then_some(best)
}

fn capsule_normal(p: V3, c: &Capsule) -> V3 {
    let ba = c.b - c.a;
    let h = ((p - c.a).dot(ba) / ba.dot(ba).max(1e-12)).clamp(0.0, 1.0);
    (p - (c.a + ba * h)).normalized()
}

impl StaticScene {
    /// The nearest hit of the ray `o + t·d` (|d| = 1) before `tmax`.
    pub(crate) fn trace(&self, dy: &DynScene, o: V3, d: V3, tmax: f64) -> Option<Hit> {
        let stat = self.trace_static(&dy.key_depth, o, d, tmax);
        let tbest = stat.map_or(tmax, |h| h.t);
        self.trace_dynamic(dy, o, d, tbest).or(stat)
    }

    /// The nearest hit on the static geometry (desk, case, caps with their depths `key_depth`,
    /// 0 where missing) before `tmax`.
    pub(crate) fn trace_static(&self, key_depth: &[f64], o: V3, d: V3, tmax: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut tbest = tmax;
        // Desk plane.
        if d.z > 1e-9 {
            let t = (self.desk_z - o.z) / d.z;
            if t > 1e-6 && t < tbest {
                tbest = t;
                best = Some(Hit {
                    t,
                    n: v3(0.0, 0.0, -1.0),
                    mat: Mat::Desk,
                });
            }
        }
        if !self.printed {
            // Case box.
            let [u0, u1, v0, v1] = self.case;
            if let Some((t, n)) = ray_box(
                o,
                d,
                v3(u0, v0, self.case_top),
                v3(u1, v1, self.desk_z),
                tbest,
            ) {
                tbest = t;
                best = Some(Hit {
                    t,
                    n,
                    mat: Mat::Case,
                });
            }
            // Caps: only where the ray is within the cap slab.
            if d.z > 1e-9 {
                let ta = ((0.0 - o.z) / d.z).max(0.0);
                let tb = ((self.case_top - o.z) / d.z).min(tbest);
                if tb > ta {
                    let (pa, pb) = (o + d * ta, o + d * tb);
                    let mut ids = [0u32; 64];
                    let n = self.cells(
                        pa.x.min(pb.x),
                        pa.x.max(pb.x),
                        pa.y.min(pb.y),
                        pa.y.max(pb.y),
                        &mut ids,
                    );
                    for &bi in &ids[..n] {
                        let bx = &self.boxes[bi as usize];
                        let top = key_depth.get(bx.key).copied().unwrap_or(0.0);
                        if let Some((t, nn)) = ray_box(
                            o,
                            d,
                            v3(bx.u0, bx.v0, top),
                            v3(bx.u1, bx.v1, self.case_top),
                            tbest,
                        ) {
                            tbest = t;
                            best = Some(Hit {
                                t,
                                n: nn,
                                mat: Mat::Cap(bx.key, nn.z < -0.5),
                            });
                        }
                    }
                }
            }
        }
        best
    }

    /// The nearest hit on the moving geometry (hands, markers) before `tbest`, if any: with
    /// `tbest` the static hit's distance, [`StaticScene::trace`] is this hit or else the static one.
    pub(crate) fn trace_dynamic(&self, dy: &DynScene, o: V3, d: V3, tmax: f64) -> Option<Hit> {
        self.trace_dynamic_in(dy, o, d, tmax, None)
    }

    /// As [`StaticScene::trace_dynamic`], testing only the capsules in `masks` (one bit mask per
    /// group, hands in order; capsules past the 32nd are always tested). When the capsules left
    /// out cannot be hit by this ray, the result is bit-identical to the full test: the same
    /// tests run in the same order with the same running distance.
    pub(crate) fn trace_dynamic_in(
        &self,
        dy: &DynScene,
        o: V3,
        d: V3,
        tmax: f64,
        masks: Option<&[u32]>,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut tbest = tmax;
        let mut gi = 0;
        // Hands: hand sphere, then group spheres, then capsules.
        for hg in &dy.hands {
            let hm = masks.map(|m| &m[gi..gi + hg.groups.len()]);
            gi += hg.groups.len();
            if hm.is_some_and(|m| m.iter().all(|&b| b == 0)) {
                continue;
            }
            if !sphere_maybe(o, d, hg.c, hg.r, tbest) {
                continue;
            }
            for (k, g) in hg.groups.iter().enumerate() {
                let gm = hm.map_or(u32::MAX, |m| m[k]);
                if gm == 0 || !sphere_maybe(o, d, g.c, g.r, tbest) {
                    continue;
                }
                for (ci, cap) in g.caps.iter().enumerate() {
                    if ci < 32 && gm & (1 << ci) == 0 {
                        continue;
                    }
                    if let Some(t) = capsule_hit(o, d, cap)
                        && t < tbest
                    {
                        tbest = t;
                        best = Some(Hit {
                            t,
                            n: capsule_normal(o + d * t, cap),
                            mat: Mat::Skin,
                        });
                    }
                }
            }
        }
        for (c, r) in &dy.markers {
            let oc = o - *c;
            let b = d.dot(oc);
            let h = b * b - (oc.dot(oc) - r * r);
            if h >= 0.0 {
                let t = -b - h.sqrt();
                if t > 1e-6 && t < tbest {
                    tbest = t;
                    best = Some(Hit {
                        t,
                        n: (o + d * t - *c).normalized(),
                        mat: Mat::Marker,
                    });
                }
            }
        }
        best
    }

    /// Whether anything that casts shadows (the hands) blocks the ray toward the light, testing
    /// only the capsules in `masks` (as in [`StaticScene::trace_dynamic_in`]; `None`: all).
    pub(crate) fn occluded_in(&self, dy: &DynScene, o: V3, d: V3, masks: Option<&[u32]>) -> bool {
        let mut gi = 0;
        for hg in &dy.hands {
            let hm = masks.map(|m| &m[gi..gi + hg.groups.len()]);
            gi += hg.groups.len();
            if hm.is_some_and(|m| m.iter().all(|&b| b == 0)) {
                continue;
            }
            if !sphere_maybe(o, d, hg.c, hg.r, f64::INFINITY) {
                continue;
            }
            for (k, g) in hg.groups.iter().enumerate() {
                let gm = hm.map_or(u32::MAX, |m| m[k]);
                if gm != 0
                    && sphere_maybe(o, d, g.c, g.r, f64::INFINITY)
                    && g.caps.iter().enumerate().any(|(ci, cap)| {
                        (ci >= 32 || gm & (1 << ci) != 0) && capsule_hit(o, d, cap).is_some()
                    })
                {
                    return true;
                }
            }
        }
        false
    }
}
