//! The static-scene cache: the camera, the desk, the case and the caps do not move during a clip,
//! so the primary hit of every sample ray on them, its surface colour and its lighting terms are
//! computed once per view ([`StaticCache::new`]). Per frame only what the moving geometry can
//! change is traced again ([`render_view_cached`]):
//!
//! - rays that may hit a hand or a marker: the moving geometry alone, against the cached
//!   distance of the static hit (exactly what the full tracer does after the static part);
//! - shadow rays that may be blocked by a hand;
//! - every ray whose static hit is on a key that is not at rest (pressing a key only removes
//!   material from its box, so no other ray changes), fully.
//!
//! "May" is decided per 8 × 8 pixel tile by conservative cone tests: a tile's primary rays lie
//! in a cone around their mean direction (half-width `E` as a chord), its shadow rays start in a
//! ball around their origins and run in the cone of the light's disc, and a ray can only hit a
//! capsule whose axis segment comes within `r + ρ + t·E` (plus a 1 mm + 10⁻³·distance margin for
//! rounding) of the cone's axis. A tile that no test flags is the cached per-pixel sum of its
//! samples. Everything else runs the same floating-point operations in the same order as
//! [`crate::render::render_view`], so the output is bit-identical to it (tested).

use rayon::prelude::*;
use stereotype_core::{Image, Rgb8};

use crate::hand::Capsule;
use crate::math::{V3, v3};
use crate::render::{
    FrameScene, ROWS_PER_BAND, SKY, Shading, View, combine, diffuse_term, light_dir, noise_key,
    render_view, sensor, shade, shade_hit_in, specular, surface,
};
use crate::scene::{DynScene, Mat, Rgb, StaticScene};

/// Tile side in pixels (a divisor of the band height, so a band holds whole rows of tiles).
const TILE: usize = 4;
/// Block side: a band's height; a block's masks bound those of its tiles.
const BLOCK: usize = ROWS_PER_BAND;
const _: () = assert!(BLOCK.is_multiple_of(TILE));

const VALID: u8 = 1; // the sample has a ray
const HIT: u8 = 2; // the ray hits the static scene
const CAN_LIT: u8 = 4; // n·l > −wrap
const SPEC: u8 = 8; // glossy surface
const NOCACHE: u8 = 16; // not representable here: always traced in full
const NO_KEY: u16 = u16::MAX;

/// One sample's static hit.
#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    albedo: Rgb,
    dmax: f32,
    spec: f32,
    t: f64,
    flags: u8,
    /// `(nx + 1) + 3 (ny + 1) + 9 (nz + 1)` for an axis-aligned unit normal.
    normal: u8,
    /// Key index of a cap hit, `NO_KEY` otherwise.
    key: u16,
}

fn encode_normal(n: V3) -> Option<u8> {
    let c = |v: f64| -> Option<u8> {
        if v == -1.0 {
            Some(0)
        } else if v == 0.0 {
            Some(1)
        } else if v == 1.0 {
            Some(2)
        } else {
            None
        }
    };
    Some(c(n.x)? + 3 * c(n.y)? + 9 * c(n.z)?)
}

fn decode_normal(code: u8) -> V3 {
    let c = |k: u8| f64::from(k) - 1.0;
    v3(c(code % 3), c(code / 3 % 3), c(code / 9))
}

/// A tile's bounding cones.
#[derive(Clone, Debug, Default)]
struct Tile {
    /// Any sample with a ray.
    any: bool,
    /// Some sample must always be traced in full.
    force: bool,
    /// Mean primary direction and the largest chord `|d − d0|`.
    d0: V3,
    e: f64,
    /// Ball of the shadow-ray origins (centre, radius); `rho < 0` when no sample needs a shadow ray.
    q: V3,
    rho: f64,
    /// Keys whose caps some sample hits: `keys[k0..k1]` of the cache.
    k0: usize,
    k1: usize,
}

/// Per-view cache of the static scene's hits, colours and lighting terms (see the module doc).
#[derive(Clone, Debug)]
pub struct StaticCache {
    width: usize,
    height: usize,
    spp: usize,
    samples: Vec<Sample>,
    /// Per pixel, the sum of its samples' colours when nothing moves near it.
    pixel: Vec<Rgb>,
    tiles: Vec<Tile>,
    tiles_x: usize,
    /// Coarser tiles (one per band width): their masks bound those of the tiles inside.
    blocks: Vec<Tile>,
    blocks_x: usize,
    block_keys: Vec<u16>,
    keys: Vec<u16>,
    /// The lighting the colours were computed with.
    ambient: f32,
    intensity: f32,
    disc: Vec<V3>,
    /// Light cone: mean disc direction and the largest chord to a disc direction.
    l0: V3,
    el: f64,
}

impl StaticCache {
    /// Traces every sample of `view` against the static scene `world` lit by `sh`.
    #[must_use]
    pub fn new(view: &View, world: &StaticScene, sh: &Shading) -> StaticCache {
        let (w, h, spp) = (view.width, view.height, view.spp);
        let o = view.origin;
        let samples: Vec<Sample> = (0..h)
            .into_par_iter()
            .flat_map_iter(|y| {
                (0..w * spp).map(move |i| {
                    let s = i % spp;
                    let [dx, dy, dz] = view.dirs[y * w * spp + i];
                    if dx == 0.0 && dy == 0.0 && dz == 0.0 {
                        return Sample::default();
                    }
                    let d = v3(f64::from(dx), f64::from(dy), f64::from(dz));
                    static_sample(world, sh, o, d, s, spp)
                })
            })
            .collect();
        let pixel: Vec<Rgb> = (0..w * h)
            .map(|p| {
                let mut acc = [0.0f32; 3];
                for smp in &samples[p * spp..(p + 1) * spp] {
                    if smp.flags & VALID == 0 {
                        continue;
                    }
                    let c = static_colour(sh, smp, smp.flags & CAN_LIT != 0);
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
                acc
            })
            .collect();
        let l0 = sh
            .disc
            .iter()
            .fold(V3::default(), |a, &l| a + l)
            .normalized();
        let el = sh.disc.iter().map(|&l| (l - l0).norm()).fold(0.0, f64::max);
        let (tiles, tiles_x, keys) = build_tiles(view, &samples, TILE);
        let (blocks, blocks_x, block_keys) = build_tiles(view, &samples, BLOCK);
        StaticCache {
            width: w,
            height: h,
            spp,
            samples,
            pixel,
            tiles,
            tiles_x,
            blocks,
            blocks_x,
            block_keys,
            keys,
            ambient: sh.ambient,
            intensity: sh.intensity,
            disc: sh.disc.clone(),
            l0,
            el,
        }
    }

    /// Whether this cache was made for `view` lit by `sh`.
    fn fits(&self, view: &View, sh: &Shading) -> bool {
        self.width == view.width
            && self.height == view.height
            && self.spp == view.spp
            && self.ambient.to_bits() == sh.ambient.to_bits()
            && self.intensity.to_bits() == sh.intensity.to_bits()
            && self.disc == sh.disc
    }
}

/// The bounding cones of the `size` × `size` tiles of a view, row-major, the tiles per row, and
/// the key lists the tiles point into.
fn build_tiles(view: &View, samples: &[Sample], size: usize) -> (Vec<Tile>, usize, Vec<u16>) {
    let (w, h, spp, o) = (view.width, view.height, view.spp, view.origin);
    let tiles_x = w.div_ceil(size);
    let tiles_y = h.div_ceil(size);
    let mut tiles = Vec::with_capacity(tiles_x * tiles_y);
    let mut keys = Vec::new();
    let shadowed = |smp: &Sample| smp.flags & (HIT | CAN_LIT) == HIT | CAN_LIT;
    for ty in 0..tiles_y {
        for tx in 0..tiles_x {
            let mut t = Tile {
                rho: -1.0,
                k0: keys.len(),
                ..Tile::default()
            };
            let mut sum = V3::default();
            let mut lo = v3(f64::MAX, f64::MAX, f64::MAX);
            let mut hi = v3(f64::MIN, f64::MIN, f64::MIN);
            let pixels = || {
                (ty * size..((ty + 1) * size).min(h)).flat_map(move |y| {
                    (tx * size..((tx + 1) * size).min(w)).map(move |x| y * w + x)
                })
            };
            let rays = || {
                pixels()
                    .flat_map(|p| (p * spp..(p + 1) * spp).map(|i| (i, &samples[i])))
                    .filter(|(_, smp)| smp.flags & VALID != 0)
            };
            for (i, smp) in rays() {
                t.any = true;
                t.force |= smp.flags & NOCACHE != 0;
                let d = dir(view, i);
                sum = sum + d.normalized();
                if shadowed(smp) {
                    let q = o + d * smp.t + decode_normal(smp.normal) * 0.05;
                    lo = v3(lo.x.min(q.x), lo.y.min(q.y), lo.z.min(q.z));
                    hi = v3(hi.x.max(q.x), hi.y.max(q.y), hi.z.max(q.z));
                    t.rho = 0.0;
                }
                if smp.key != NO_KEY && !keys[t.k0..].contains(&smp.key) {
                    keys.push(smp.key);
                }
            }
            t.k1 = keys.len();
            t.d0 = sum.normalized();
            if t.rho >= 0.0 {
                t.q = (lo + hi) * 0.5;
            }
            for (i, smp) in rays() {
                let d = dir(view, i);
                t.e = t.e.max((d.normalized() - t.d0).norm());
                if shadowed(smp) {
                    let q = o + d * smp.t + decode_normal(smp.normal) * 0.05;
                    t.rho = t.rho.max((q - t.q).norm());
                }
            }
            tiles.push(t);
        }
    }
    (tiles, tiles_x, keys)
}

#[inline]
fn dir(view: &View, i: usize) -> V3 {
    let [dx, dy, dz] = view.dirs[i];
    v3(f64::from(dx), f64::from(dy), f64::from(dz))
}

/// The static hit of one sample ray and its lighting terms.
fn static_sample(world: &StaticScene, sh: &Shading, o: V3, d: V3, s: usize, spp: usize) -> Sample {
    let Some(hit) = world.trace_static(&[], o, d, 1e7) else {
        return Sample {
            flags: VALID,
            key: NO_KEY,
            ..Sample::default()
        };
    };
    let nocache = Sample {
        flags: VALID | NOCACHE,
        key: NO_KEY,
        ..Sample::default()
    };
    let (Some(normal), Some((albedo, gloss, wrap))) =
        (encode_normal(hit.n), surface(world, o + d * hit.t, hit.mat))
    else {
        return nocache;
    };
    let key = match hit.mat {
        Mat::Cap(k, _) => match u16::try_from(k) {
            Ok(k) if k != NO_KEY => k,
            _ => return nocache,
        },
        _ => NO_KEY,
    };
    let l = light_dir(sh, s, spp);
    let (dmax, can_lit) = diffuse_term(hit.n, l, wrap);
    let mut flags = VALID | HIT;
    let mut spec = 0.0;
    if can_lit {
        flags |= CAN_LIT;
    }
    if gloss > 0.0 {
        flags |= SPEC;
        if can_lit {
            spec = specular(sh, hit.n, l, d, gloss);
        }
    }
    Sample {
        albedo,
        dmax,
        spec,
        t: hit.t,
        flags,
        normal,
        key,
    }
}

#[inline]
fn static_colour(sh: &Shading, smp: &Sample, lit: bool) -> Rgb {
    if smp.flags & HIT == 0 {
        return SKY;
    }
    combine(
        sh,
        smp.albedo,
        smp.dmax,
        (smp.flags & SPEC != 0).then_some(smp.spec),
        lit,
    )
}

/// Whether a ray starting within `rho` of `q`, running within chord `e` of the unit direction
/// `d0`, may reach the sphere `(c, r)` (conservative, with a rounding margin).
#[inline]
fn cone_sphere(q: V3, d0: V3, e: f64, rho: f64, c: V3, r: f64) -> bool {
    let qc = c - q;
    let along = qc.dot(d0);
    let dist = qc.norm();
    let margin = 1.0 + 1e-3 * dist;
    if along < -(r + rho + margin) {
        return false;
    }
    let perp = (qc - d0 * along).norm();
    perp <= r + rho + (dist + r + rho) * e + margin
}

/// As [`cone_sphere`] for a capsule: the distance from the cone's axis to the capsule's segment.
#[inline]
fn cone_capsule(q: V3, d0: V3, e: f64, rho: f64, cap: &Capsule) -> bool {
    let (qa, qb) = (cap.a - q, cap.b - q);
    let (sa, sb) = (qa.dot(d0), qb.dot(d0));
    let far = qa.norm().max(qb.norm());
    let margin = 1.0 + 1e-3 * far;
    if sa.max(sb) < -(cap.r + rho + margin) {
        return false;
    }
    // Distance from the axis line to the segment: the segment projected on the plane normal to d0.
    let (pa, pb) = (qa - d0 * sa, qb - d0 * sb);
    let ab = pb - pa;
    let len2 = ab.dot(ab);
    let u = if len2 > 1e-18 {
        (-pa.dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let perp = (pa + ab * u).norm();
    perp <= cap.r + rho + (far + cap.r + rho) * e + margin
}

/// The capsules of the hands in `st` that a ray of the cone may meet, one bit mask per group
/// (hands in order) written to `out` (the same hierarchy as the tracer: hand sphere, group
/// sphere, capsule); whether any bit is set.
fn hands_near(
    st: &DynScene,
    q: V3,
    d0: V3,
    e: f64,
    rho: f64,
    prior: Option<&[u32]>,
    out: &mut [u32],
) -> bool {
    let mut any = false;
    let mut gi = 0;
    for hg in &st.hands {
        let ng = hg.groups.len();
        let hand = prior.is_none_or(|p| p[gi..gi + ng].iter().any(|&m| m != 0))
            && cone_sphere(q, d0, e, rho, hg.c, hg.r);
        for g in &hg.groups {
            let pm = prior.map_or(u32::MAX, |p| p[gi]);
            let mut m = 0u32;
            if hand && pm != 0 && cone_sphere(q, d0, e, rho, g.c, g.r) {
                for (ci, cap) in g.caps.iter().enumerate() {
                    if ci >= 32 {
                        // Past the mask: always tested by the tracer; flag the group.
                        m |= 1;
                    } else if pm & (1 << ci) != 0 && cone_capsule(q, d0, e, rho, cap) {
                        m |= 1 << ci;
                    }
                }
            }
            out[gi] = m;
            any |= m != 0;
            gi += 1;
        }
    }
    any
}

/// What may change in a tile, per time sample (bit `k` for state `k`; all bits past 64).
#[derive(Clone, Copy, Default)]
struct TileFlags {
    primary: u64,
    shadow: u64,
    keys: u64,
}

fn bit(k: usize) -> u64 {
    if k < 64 { 1 << k } else { u64::MAX }
}

/// The flags of tile `t` and, in `masks` (`stride` entries: per state, the primary masks then
/// the shadow masks of its groups, states one after the other), which capsules each may meet.
///
/// `prior`: the masks of the enclosing block (the same layout), which bound these; `skin`:
/// whether to compute the skin-shadow masks too.
fn tile_flags(
    cache: &StaticCache,
    t: &Tile,
    keys: &[u16],
    o: V3,
    states: &[DynScene],
    prior: Option<&[u32]>,
    skin: bool,
    masks: &mut [u32],
) -> TileFlags {
    let mut f = TileFlags::default();
    masks.fill(0);
    if !t.any {
        return f;
    }
    let mut off = 0;
    for (k, st) in states.iter().enumerate() {
        let ng = groups(st);
        let (prim, rest) = masks[off..off + 3 * ng].split_at_mut(ng);
        let (rest, skin_out) = rest.split_at_mut(ng);
        let pp = prior.map(|p| &p[off..off + ng]);
        let ps = prior.map(|p| &p[off + ng..off + 2 * ng]);
        off += 3 * ng;
        let near = hands_near(st, o, t.d0, t.e, 0.0, pp, prim);
        if near && skin {
            // A skin hit lies on a candidate capsule: the ball around those capsules holds the
            // shadow origins of skin hits (the 0.05 mm offset and rounding added).
            skin_masks(st, prim, cache, skin_out);
        }
        if t.force
            || near
            || st
                .markers
                .iter()
                .any(|&(c, r)| cone_sphere(o, t.d0, t.e, 0.0, c, r))
        {
            f.primary |= bit(k);
        }
        if t.rho >= 0.0 && hands_near(st, t.q, cache.l0, cache.el, t.rho, ps, rest) {
            f.shadow |= bit(k);
        }
        if keys[t.k0..t.k1]
            .iter()
            .any(|&key| st.key_depth.get(usize::from(key)).copied().unwrap_or(0.0) != 0.0)
        {
            f.keys |= bit(k);
        }
    }
    f
}

/// The capsules that may shadow a skin hit on one of the capsules in `prim` (shadow masks into
/// `out`).
fn skin_masks(st: &DynScene, prim: &[u32], cache: &StaticCache, out: &mut [u32]) {
    // The candidate capsules' bounding balls, widened by the shadow offset and rounding.
    let balls = || {
        st.hands
            .iter()
            .flat_map(|hg| hg.groups.iter())
            .zip(prim)
            .flat_map(|(g, &m)| {
                g.caps
                    .iter()
                    .enumerate()
                    .filter(move |(ci, _)| *ci >= 32 || m & (1 << ci) != 0)
                    .map(|(_, cap)| {
                        let half = (cap.b - cap.a).norm() * 0.5;
                        ((cap.a + cap.b) * 0.5, half + cap.r + 0.06)
                    })
            })
    };
    let (sum, n) = balls().fold((V3::default(), 0usize), |(a, n), b| (a + b.0, n + 1));
    let c = sum * (1.0 / n.max(1) as f64);
    let rho = balls().map(|b| (b.0 - c).norm() + b.1).fold(0.0, f64::max);
    hands_near(st, c, cache.l0, cache.el, rho, None, out);
}

fn groups(st: &DynScene) -> usize {
    st.hands.iter().map(|h| h.groups.len()).sum()
}

/// Renders one view like [`render_view`], reusing `cache` (made for this view and lighting;
/// otherwise this is [`render_view`]). The output is bit-identical to [`render_view`]'s.
pub fn render_view_cached(
    view: &View,
    cache: &StaticCache,
    fs: &FrameScene<'_>,
    sh: &Shading,
    cam_id: u64,
    out: &mut Image<Rgb8>,
) {
    if !cache.fits(view, sh) || fs.states.is_empty() {
        render_view(view, fs, sh, cam_id, out);
        return;
    }
    let (w, spp) = (view.width, view.spp);
    let nts = fs.states.len();
    let drift = sh.drift_at(fs.t) * sh.exposure;
    let key0 = noise_key(sh, fs.index, cam_id);
    let o = view.origin;
    // Mask layout of a tile: per state, primary then shadow masks of its groups.
    let offsets: Vec<usize> = fs
        .states
        .iter()
        .scan(0, |acc, st| {
            let at = *acc;
            *acc += 3 * groups(st);
            Some(at)
        })
        .collect();
    let stride: usize = fs.states.iter().map(|st| 3 * groups(st)).sum();
    out.par_row_bands_mut(ROWS_PER_BAND)
        .for_each(|(y0, mut band)| {
            // The band's tiles, row-major from its first tile row.
            let t0 = y0 / TILE * cache.tiles_x;
            let nt = band.height().div_ceil(TILE) * cache.tiles_x;
            let b0 = y0 / BLOCK * cache.blocks_x;
            let mut bmasks = vec![0u32; stride.max(1) * cache.blocks_x];
            let bflags: Vec<TileFlags> = bmasks
                .chunks_mut(stride.max(1))
                .enumerate()
                .map(|(i, m)| {
                    let b = &cache.blocks[b0 + i];
                    tile_flags(cache, b, &cache.block_keys, o, fs.states, None, false, m)
                })
                .collect();
            let mut masks = vec![0u32; stride.max(1) * nt];
            let flags: Vec<TileFlags> = masks
                .chunks_mut(stride.max(1))
                .take(nt)
                .enumerate()
                .map(|(i, m)| {
                    let bx = (i % cache.tiles_x) * TILE / BLOCK;
                    let bf = bflags[bx];
                    if bf.primary | bf.shadow | bf.keys == 0 {
                        m.fill(0);
                        return TileFlags::default();
                    }
                    let prior = &bmasks[bx * stride..(bx + 1) * stride];
                    let t = &cache.tiles[t0 + i];
                    tile_flags(cache, t, &cache.keys, o, fs.states, Some(prior), true, m)
                })
                .collect();
            for by in 0..band.height() {
                let y = y0 + by;
                let row = band.row_mut(by);
                for (x, px) in row.iter_mut().enumerate() {
                    let p = y * w + x;
                    let pkey = key0 ^ (p as u64).wrapping_mul(0x9E37_79B9);
                    let ti = by / TILE * cache.tiles_x + x / TILE;
                    let f = flags[ti];
                    let tile_masks = &masks[ti * stride..(ti + 1) * stride];
                    if f.primary | f.shadow | f.keys == 0 {
                        *px = sensor(sh, cache.pixel[p], spp, drift, pkey);
                        continue;
                    }
                    let mut acc = [0.0f32; 3];
                    for s in 0..spp {
                        let smp = &cache.samples[p * spp + s];
                        if smp.flags & VALID == 0 {
                            continue;
                        }
                        let d = dir(view, p * spp + s);
                        let k = s % nts;
                        let st = &fs.states[k];
                        let ng = groups(st);
                        let prim = &tile_masks[offsets[k]..offsets[k] + ng];
                        let shad = &tile_masks[offsets[k] + ng..offsets[k] + 2 * ng];
                        let skin = &tile_masks[offsets[k] + 2 * ng..offsets[k] + 3 * ng];
                        let c = if f.keys & bit(k) != 0
                            && smp.key != NO_KEY
                            && st
                                .key_depth
                                .get(usize::from(smp.key))
                                .copied()
                                .unwrap_or(0.0)
                                != 0.0
                            || smp.flags & NOCACHE != 0
                        {
                            shade(fs.world, st, sh, o, d, s, spp).0
                        } else {
                            let tb = if smp.flags & HIT != 0 { smp.t } else { 1e7 };
                            let dynamic = if f.primary & bit(k) != 0 {
                                fs.world.trace_dynamic_in(st, o, d, tb, Some(prim))
                            } else {
                                None
                            };
                            if let Some(hit) = dynamic {
                                shade_hit_in(fs.world, st, sh, o, d, &hit, s, spp, Some(skin))
                            } else {
                                let mut lit = smp.flags & (HIT | CAN_LIT) == HIT | CAN_LIT;
                                if lit && f.shadow & bit(k) != 0 {
                                    let n = decode_normal(smp.normal);
                                    let at = o + d * smp.t + n * 0.05;
                                    lit = !fs.world.occluded_in(
                                        st,
                                        at,
                                        light_dir(sh, s, spp),
                                        Some(shad),
                                    );
                                }
                                static_colour(sh, smp, lit)
                            }
                        };
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                    }
                    *px = sensor(sh, acc, spp, drift, pkey);
                }
            }
        });
    if sh.jpeg > 0 {
        crate::render::jpeg_round_trip(out, sh.jpeg);
    }
}
