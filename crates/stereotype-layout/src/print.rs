//! A printable keyboard at true scale: key caps with outlines and legends, inside a textured
//! border that feature matchers register well (`stereotype layout print`).
//!
//! [`render`] draws a [`Layout`] into a grey [`Image<u8>`] at a chosen millimetres-per-pixel;
//! the returned [`PrintedKeyboard`] also carries the mapping between layout millimetres and
//! pixels, so the same picture serves as a registration template. [`with_phys_chunk`] adds a
//! PNG `pHYs` chunk so printers and viewers know the true size.
//!
//! Drawing order: the border texture over the whole sheet, then a plain paper area around the
//! keys (`margin_mm`), then each cap (dark outline, light fill, legends in its upper-left
//! corner so the cap centre stays plain), then a 100 mm scale bar in the bottom margin to check
//! the printer did not rescale.
//!
//! The border texture is a random black/white checker of `texture_cell_mm` cells overlaid with
//! random discs of both colours (radii ½–1½ cells): corners and blobs at two scales, no
//! repetition, so FAST/ORB keypoints are dense and their descriptors distinctive. It is a pure
//! function of the seed.

use stereotype_core::{Image, ImageViewMut, draw};

use crate::{Layout, RectMm};

/// Paper (background) grey level.
pub const PAPER: u8 = 255;
/// Key cap fill grey level.
pub const CAP: u8 = 232;
/// Cap outline and legend grey level.
pub const INK: u8 = 24;
/// Dark texture grey level.
const TEX_DARK: u8 = 16;
/// Light texture grey level.
const TEX_LIGHT: u8 = 240;

/// What can go wrong when rendering a sheet.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PrintError {
    /// A parameter is outside its allowed range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// The field of [`PrintParams`].
        name: &'static str,
        /// The value given.
        got: f64,
        /// The allowed range.
        expected: &'static str,
    },
    /// The layout has no keys.
    #[error("layout `{name}` has no keys to print")]
    EmptyLayout {
        /// The layout's name.
        name: String,
    },
    /// The sheet would be too large to draw.
    #[error(
        "the sheet is {width}x{height} pixels at {dpi:.0} dpi: expected at most {max} pixels \
         (lower the dpi)"
    )]
    TooLarge {
        /// Width in pixels.
        width: f64,
        /// Height in pixels.
        height: f64,
        /// The resolution asked for.
        dpi: f64,
        /// [`MAX_PIXELS`].
        max: usize,
    },
}

/// How to draw a printable keyboard.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrintParams {
    /// Millimetres per pixel (`25.4 / dpi`).
    pub mm_per_px: f64,
    /// Width of the textured border around the keys, in mm.
    pub border_mm: f64,
    /// Plain paper between the keys and the border, in mm (holds the scale bar).
    pub margin_mm: f64,
    /// How much smaller than its pitch cell a cap is drawn, on each side, in mm.
    pub cap_inset_mm: f64,
    /// Thickness of the cap outlines, in mm.
    pub outline_mm: f64,
    /// Height of the legends, in mm (smaller where a legend would not fit its cap).
    pub legend_mm: f64,
    /// Cell size of the border's checker texture, in mm.
    pub texture_cell_mm: f64,
    /// Seed of the border texture.
    pub seed: u64,
    /// Whether to draw legends.
    pub legends: bool,
    /// Whether to draw the 100 mm scale bar in the bottom margin.
    pub scale_bar: bool,
}

impl Default for PrintParams {
    /// 300 dpi, a 30 mm border of 5 mm cells, a 10 mm margin, caps 0.8 mm inside their 19.05 mm
    /// cell with 0.5 mm outlines and 3.5 mm legends (about the size of keycap print).
    fn default() -> Self {
        PrintParams {
            mm_per_px: 25.4 / 300.0,
            border_mm: 30.0,
            margin_mm: 10.0,
            cap_inset_mm: 0.8,
            outline_mm: 0.5,
            legend_mm: 3.5,
            texture_cell_mm: 5.0,
            seed: 1,
            legends: true,
            scale_bar: true,
        }
    }
}

/// The largest sheet [`render`] draws, in pixels (2²⁸, as the image decoders accept).
pub const MAX_PIXELS: usize = 1 << 28;

impl PrintParams {
    /// Parameters for a resolution in dots per inch, the rest default.
    #[must_use]
    pub fn at_dpi(dpi: f64) -> PrintParams {
        PrintParams {
            mm_per_px: 25.4 / dpi,
            ..PrintParams::default()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`PrintError::InvalidParam`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), PrintError> {
        let check = |name: &'static str, v: f64, ok: bool, expected: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(PrintError::InvalidParam {
                    name,
                    got: v,
                    expected,
                })
            }
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let non_neg = |v: f64| v.is_finite() && v >= 0.0;
        let m = self.mm_per_px;
        check(
            "mm_per_px",
            m,
            pos(m) && m <= 10.0,
            "0 < mm_per_px ≤ 10 (2.54 dpi and up)",
        )?;
        let nn = "a finite value ≥ 0 mm";
        let p = "a finite value > 0 mm";
        check("border_mm", self.border_mm, non_neg(self.border_mm), nn)?;
        check("margin_mm", self.margin_mm, non_neg(self.margin_mm), nn)?;
        check(
            "cap_inset_mm",
            self.cap_inset_mm,
            non_neg(self.cap_inset_mm),
            nn,
        )?;
        check("outline_mm", self.outline_mm, pos(self.outline_mm), p)?;
        check("legend_mm", self.legend_mm, pos(self.legend_mm), p)?;
        check(
            "texture_cell_mm",
            self.texture_cell_mm,
            pos(self.texture_cell_mm),
            p,
        )?;
        Ok(())
    }
}

/// A rendered keyboard sheet and where the layout lies on it.
#[derive(Clone, Debug)]
pub struct PrintedKeyboard {
    /// The sheet, grey: [`PAPER`], [`CAP`], [`INK`] and the border texture.
    pub image: Image<u8>,
    /// Millimetres per pixel.
    pub mm_per_px: f64,
    /// Layout coordinates `(u, v)` in mm of the sheet's top-left corner (the outer corner of the
    /// top-left pixel, not its centre).
    pub origin_mm: (f64, f64),
    /// The key area with its margin (the plain paper inside the texture), in layout mm.
    pub inner_mm: RectMm,
}

impl PrintedKeyboard {
    /// Pixel coordinates (centres at integers, DESIGN.md §3) of the layout point `(u, v)` mm.
    #[must_use]
    pub fn px_from_mm(&self, u: f64, v: f64) -> (f64, f64) {
        (
            (u - self.origin_mm.0) / self.mm_per_px - 0.5,
            (v - self.origin_mm.1) / self.mm_per_px - 0.5,
        )
    }

    /// Layout coordinates in mm of the pixel position `(x, y)` (centres at integers).
    #[must_use]
    pub fn mm_from_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.origin_mm.0 + (x + 0.5) * self.mm_per_px,
            self.origin_mm.1 + (y + 0.5) * self.mm_per_px,
        )
    }

    /// Resolution in dots per inch.
    #[must_use]
    pub fn dpi(&self) -> f64 {
        25.4 / self.mm_per_px
    }
}

/// Renders `layout` as a printable sheet (see the module docs for what is drawn).
///
/// The sheet spans the layout's [`Layout::bounds`] grown by `margin_mm + border_mm` on every
/// side, so its size in pixels is `(bounds + 2·(margin + border)) / mm_per_px`, rounded.
///
/// # Errors
/// Invalid parameters ([`PrintError::InvalidParam`]), an empty layout, or a sheet of more than
/// [`MAX_PIXELS`] pixels.
pub fn render(layout: &Layout, params: &PrintParams) -> Result<PrintedKeyboard, PrintError> {
    params.validate()?;
    if layout.keys().is_empty() {
        return Err(PrintError::EmptyLayout {
            name: layout.name.clone(),
        });
    }
    let b = layout.bounds();
    let grow = params.margin_mm + params.border_mm;
    let origin = (b.u - grow, b.v - grow);
    let (w_mm, h_mm) = (b.w + 2.0 * grow, b.h + 2.0 * grow);
    let s = params.mm_per_px;
    let (w, h) = ((w_mm / s).round(), (h_mm / s).round());
    if !(w >= 1.0 && h >= 1.0 && w * h <= MAX_PIXELS as f64) {
        return Err(PrintError::TooLarge {
            width: w,
            height: h,
            dpi: 25.4 / s,
            max: MAX_PIXELS,
        });
    }
    let (w, h) = (w as usize, h as usize);
    let inner = RectMm {
        u: b.u - params.margin_mm,
        v: b.v - params.margin_mm,
        w: b.w + 2.0 * params.margin_mm,
        h: b.h + 2.0 * params.margin_mm,
    };
    let mut sheet = PrintedKeyboard {
        image: Image::filled(w, h, PAPER),
        mm_per_px: s,
        origin_mm: origin,
        inner_mm: inner,
    };
    draw_texture(&mut sheet, params);
    let mut img = std::mem::replace(&mut sheet.image, Image::new(0, 0));
    {
        let mut view = img.view_mut();
        fill_mm(&mut view, &sheet, inner, PAPER);
        draw_caps(&mut view, &sheet, layout, params);
        if params.scale_bar {
            draw_scale_bar(&mut view, &sheet, layout, params);
        }
    }
    sheet.image = img;
    Ok(sheet)
}

/// Pixel index of the edge at layout coordinate `c` mm along an axis starting at `o` mm: the
/// pixels `edge(a)..edge(b)` are those whose centres lie in `[a, b)`.
fn edge(c: f64, o: f64, s: f64) -> i64 {
    ((c - o) / s).round() as i64
}

/// The pixel rectangle `(x, y), (w, h)` covering `r` mm.
fn px_rect(sheet: &PrintedKeyboard, r: RectMm) -> ((i64, i64), (i64, i64)) {
    let s = sheet.mm_per_px;
    let (ou, ov) = sheet.origin_mm;
    let (x0, x1) = (edge(r.u, ou, s), edge(r.u + r.w, ou, s));
    let (y0, y1) = (edge(r.v, ov, s), edge(r.v + r.h, ov, s));
    ((x0, y0), (x1 - x0, y1 - y0))
}

fn fill_mm(img: &mut ImageViewMut<'_, u8>, sheet: &PrintedKeyboard, r: RectMm, v: u8) {
    let (p, sz) = px_rect(sheet, r);
    draw::filled_rectangle(img, p, sz, v);
}

fn shrink(r: RectMm, d: f64) -> RectMm {
    RectMm {
        u: r.u + d,
        v: r.v + d,
        w: (r.w - 2.0 * d).max(0.0),
        h: (r.h - 2.0 * d).max(0.0),
    }
}

/// SplitMix64: a small, fast, well-mixed generator (Steele, Lea & Flood 2014) — enough for a
/// texture, and it keeps this crate free of a random-number dependency.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One random bit per texture cell, from the cell's coordinates and the seed.
fn cell_bit(cx: i64, cy: i64, seed: u64) -> bool {
    let mut g = SplitMix(
        seed ^ (cx as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (cy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
    );
    g.next() & 1 == 1
}

fn draw_texture(sheet: &mut PrintedKeyboard, params: &PrintParams) {
    let s = sheet.mm_per_px;
    let cell = params.texture_cell_mm;
    let (w, h) = (sheet.image.width(), sheet.image.height());
    // Checker cells are anchored to the sheet corner (not the layout origin) so the pattern
    // does not depend on where the layout's keys start.
    for (y, row) in sheet.image.rows_mut().enumerate() {
        let cy = (((y as f64 + 0.5) * s) / cell).floor() as i64;
        let mut x = 0;
        while x < w {
            let cx = (((x as f64 + 0.5) * s) / cell).floor() as i64;
            // The run of pixels in this cell.
            let end = ((((cx + 1) as f64 * cell) / s - 0.5)
                .ceil()
                .max(x as f64 + 1.0) as usize)
                .min(w);
            let v = if cell_bit(cx, cy, params.seed) {
                TEX_DARK
            } else {
                TEX_LIGHT
            };
            row[x..end].fill(v);
            x = end;
        }
    }
    // Discs: about one per two cells of sheet area, radii ½–1½ cells, both colours.
    let (w_mm, h_mm) = (w as f64 * s, h as f64 * s);
    let n = ((w_mm * h_mm) / (2.0 * cell * cell)).ceil() as usize;
    let mut g = SplitMix(params.seed.wrapping_mul(0xA076_1D64_78BD_642F) ^ 0xD1B5_4A32_D192_ED03);
    let mut view = sheet.image.view_mut();
    for _ in 0..n {
        let (u, v) = (g.unit() * w_mm, g.unit() * h_mm);
        let r = cell * (0.5 + g.unit());
        let color = if g.next() & 1 == 1 {
            TEX_DARK
        } else {
            TEX_LIGHT
        };
        let c = ((u / s - 0.5).round() as i64, (v / s - 0.5).round() as i64);
        draw::filled_circle(&mut view, c, (r / s).round() as i64, color);
    }
}

fn draw_caps(
    img: &mut ImageViewMut<'_, u8>,
    sheet: &PrintedKeyboard,
    layout: &Layout,
    params: &PrintParams,
) {
    let s = sheet.mm_per_px;
    let t = params.outline_mm;
    // Outlines first for every rectangle of every key, then the fills: a key made of two
    // rectangles (ISO Enter) keeps one outer outline.
    let caps: Vec<RectMm> = layout
        .keys()
        .iter()
        .flat_map(|k| std::iter::once(k.rect).chain(k.rect2))
        .map(|r| shrink(r, params.cap_inset_mm))
        .collect();
    for &r in &caps {
        fill_mm(img, sheet, r, INK);
    }
    for &r in &caps {
        // At least one pixel of outline however fine the outline and coarse the pixels.
        fill_mm(img, sheet, shrink(r, t.max(s)), CAP);
    }
    if !params.legends {
        return;
    }
    for key in layout.keys() {
        let cap = shrink(key.rect, params.cap_inset_mm + t.max(s));
        let pad = 1.2;
        let (top, bottom) = legends(&key.label, key.shifted.as_deref());
        let lines: Vec<&str> = [top.as_str(), bottom.as_str()]
            .into_iter()
            .filter(|l| !l.is_empty())
            .collect();
        for (i, text) in lines.iter().enumerate() {
            let avail_w = cap.w - 2.0 * pad;
            let chars = text.chars().count().max(1) as f64;
            // An 8×8 glyph scaled by k is 8k pixels: fit the height, then the width.
            let by_h = params.legend_mm / (8.0 * s);
            let by_w = avail_w / (8.0 * chars * s);
            let k = by_h.min(by_w).floor();
            if k < 1.0 {
                continue;
            }
            let (x, y) = if i == 0 {
                (cap.u + pad, cap.v + pad)
            } else {
                // The second legend sits in the lower-left corner.
                (cap.u + pad, cap.v + cap.h - pad - 8.0 * k * s)
            };
            let p = (edge(x, sheet.origin_mm.0, s), edge(y, sheet.origin_mm.1, s));
            draw::text(img, p, text, k as u32, INK);
        }
    }
}

/// The legends of a cap: letters print as one capital, keys with a shifted character print it
/// above the plain one (as on a real keycap), other keys print their label.
fn legends(label: &str, shifted: Option<&str>) -> (String, String) {
    let mut it = label.chars();
    if let (Some(c), None) = (it.next(), it.next())
        && c.is_alphabetic()
    {
        return (c.to_uppercase().collect(), String::new());
    }
    match shifted {
        Some(sh) if sh != label => (sh.to_string(), label.to_string()),
        _ => (label.to_string(), String::new()),
    }
}

fn draw_scale_bar(
    img: &mut ImageViewMut<'_, u8>,
    sheet: &PrintedKeyboard,
    layout: &Layout,
    params: &PrintParams,
) {
    let s = sheet.mm_per_px;
    let b = layout.bounds();
    // The bar and its label need 5 mm of the bottom margin, with 1.5 mm clear of the keys.
    let (bar_h, gap) = (1.0, 1.5);
    if params.margin_mm < gap + 5.0 || b.w < 100.0 {
        return;
    }
    let y = b.v + b.h + gap;
    let bar = RectMm {
        u: b.u,
        v: y,
        w: 100.0,
        h: bar_h,
    };
    fill_mm(img, sheet, bar, INK);
    // Ticks every 10 mm.
    for i in 0..=10 {
        let tick = RectMm {
            u: b.u + 10.0 * f64::from(i) - 0.15,
            v: y,
            w: 0.3,
            h: bar_h + 1.0,
        };
        fill_mm(img, sheet, tick, INK);
    }
    let text = format!("100 mm | {} | {:.0} dpi", layout.name, sheet.dpi());
    let k = (2.0 / (8.0 * s)).floor().max(1.0);
    let p = (
        edge(b.u + 102.0, sheet.origin_mm.0, s),
        edge(y - 0.5, sheet.origin_mm.1, s),
    );
    draw::text(img, p, &text, k as u32, INK);
}

/// The PNG file `png` with a `pHYs` chunk declaring `dpi` (as pixels per metre, unit 1) right
/// after `IHDR`, replacing any `pHYs` already there. `None` when `png` is not a PNG stream.
#[must_use]
pub fn with_phys_chunk(png: &[u8], dpi: f64) -> Option<Vec<u8>> {
    const SIG: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    if png.len() < 8 + 25 || png[..8] != SIG || &png[12..16] != b"IHDR" {
        return None;
    }
    if !(dpi.is_finite() && dpi > 0.0) {
        return None;
    }
    let ppm = (dpi / 0.0254).round().min(f64::from(u32::MAX)) as u32;
    let mut data = Vec::with_capacity(9);
    data.extend_from_slice(&ppm.to_be_bytes());
    data.extend_from_slice(&ppm.to_be_bytes());
    data.push(1); // unit: metre
    let mut chunk = Vec::with_capacity(21);
    chunk.extend_from_slice(&9u32.to_be_bytes());
    chunk.extend_from_slice(b"pHYs");
    chunk.extend_from_slice(&data);
    chunk.extend_from_slice(&crc32(&chunk[4..]).to_be_bytes());
    let mut out = Vec::with_capacity(png.len() + chunk.len());
    out.extend_from_slice(&png[..8]);
    let mut pos = 8;
    let mut inserted = false;
    while pos + 12 <= png.len() {
        let len = u32::from_be_bytes(png[pos..pos + 4].try_into().ok()?) as usize;
        let end = pos.checked_add(12)?.checked_add(len)?;
        if end > png.len() {
            return None;
        }
        let kind = &png[pos + 4..pos + 8];
        if kind != b"pHYs" {
            out.extend_from_slice(&png[pos..end]);
        }
        if kind == b"IHDR" && !inserted {
            out.extend_from_slice(&chunk);
            inserted = true;
        }
        pos = end;
    }
    (inserted && pos == png.len()).then_some(out)
}

/// CRC-32 (ISO 3309, the polynomial PNG uses), bit by bit: a few hundred bytes per call.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[cfg(test)]
mod tests {
    //! Sizes are checked against the analytic `(bounds + 2·(margin + border)) / mm_per_px`
    //! (±1 px for rounding), grey levels against the constants the drawing uses, and the CRC
    //! against the standard check value of CRC-32 ("123456789" → 0xCBF43926).
    use super::*;

    fn sheet(name: &str, dpi: f64) -> (Layout, PrintedKeyboard) {
        let layout = Layout::builtin(name).unwrap();
        let p = render(&layout, &PrintParams::at_dpi(dpi)).unwrap();
        (layout, p)
    }

    #[test]
    fn size_is_true_scale() {
        for (name, dpi) in [("ansi-104", 60.0), ("numpad", 150.0)] {
            let (layout, p) = sheet(name, dpi);
            let b = layout.bounds();
            let d = PrintParams::default();
            let grow = 2.0 * (d.margin_mm + d.border_mm);
            let want_w = (b.w + grow) * dpi / 25.4;
            let want_h = (b.h + grow) * dpi / 25.4;
            assert!((p.image.width() as f64 - want_w).abs() <= 1.0, "{name}");
            assert!((p.image.height() as f64 - want_h).abs() <= 1.0, "{name}");
            assert!((p.dpi() - dpi).abs() < 1e-9);
        }
    }

    #[test]
    fn caps_outlines_and_texture() {
        let (layout, p) = sheet("ansi-104", 100.0);
        let px = |u: f64, v: f64| {
            let (x, y) = p.px_from_mm(u, v);
            *p.image.get(x.round() as usize, y.round() as usize).unwrap()
        };
        for code in ["KeyF", "KeyJ", "Space", "Enter", "Digit1", "Numpad5"] {
            let k = layout.key(code).unwrap();
            let (u, v) = k.center();
            assert_eq!(px(u, v), CAP, "{code} centre");
            // The outline is INK: 0.8 mm inset + 0.25 mm into the 0.5 mm outline, on each side.
            let r = k.rect;
            let o = 0.8 + 0.25;
            assert_eq!(px(r.u + o, v), INK, "{code} left outline");
            assert_eq!(px(r.u + r.w - o, v), INK, "{code} right outline");
            assert_eq!(px(u, r.v + o), INK, "{code} top outline");
            assert_eq!(px(u, r.v + r.h - o), INK, "{code} bottom outline");
            // Between caps is paper.
            assert_eq!(px(r.u + 0.3, v), PAPER, "{code} gap");
        }
        // The border is textured: both texture levels, in roughly equal shares.
        let band: Vec<u8> = p.image.rows().take(20).flatten().copied().collect();
        let dark = band.iter().filter(|&&v| v == TEX_DARK).count() as f64 / band.len() as f64;
        assert!((0.3..0.7).contains(&dark), "dark share {dark}");
        // The texture is a function of the seed.
        let again = render(&layout, &PrintParams::at_dpi(100.0)).unwrap();
        assert_eq!(again.image, p.image);
        let other = render(
            &layout,
            &PrintParams {
                seed: 2,
                ..PrintParams::at_dpi(100.0)
            },
        )
        .unwrap();
        assert_ne!(other.image, p.image);
    }

    #[test]
    fn legends_are_drawn_off_centre() {
        let (layout, p) = sheet("ansi-104", 300.0);
        let k = layout.key("KeyQ").unwrap();
        let cap = shrink(k.rect, 0.8 + 0.5);
        // The legend box: 1.2 mm in from the cap corner, 3.5 mm high.
        let (x0, y0) = p.px_from_mm(cap.u + 1.2, cap.v + 1.2);
        let (x1, y1) = p.px_from_mm(cap.u + 5.0, cap.v + 4.7);
        let mut ink = 0;
        for y in y0.round() as usize..y1.round() as usize {
            for x in x0.round() as usize..x1.round() as usize {
                ink += usize::from(*p.image.get(x, y).unwrap() == INK);
            }
        }
        assert!(ink > 100, "the Q legend has {ink} ink pixels");
        assert_eq!(legends("q", Some("Q")), ("Q".into(), String::new()));
        assert_eq!(legends("1", Some("!")), ("!".into(), "1".into()));
        assert_eq!(legends("Enter", None), ("Enter".into(), String::new()));
    }

    #[test]
    fn mm_and_px_round_trip() {
        let (_, p) = sheet("numpad", 200.0);
        let (x, y) = p.px_from_mm(12.3, 45.6);
        let (u, v) = p.mm_from_px(x, y);
        assert!((u - 12.3).abs() < 1e-9 && (v - 45.6).abs() < 1e-9);
        // The sheet's corner pixel centre is half a pixel in from the origin.
        let (u, v) = p.mm_from_px(0.0, 0.0);
        assert!((u - p.origin_mm.0 - 0.5 * p.mm_per_px).abs() < 1e-12);
        assert!((v - p.origin_mm.1 - 0.5 * p.mm_per_px).abs() < 1e-12);
    }

    #[test]
    fn bad_params_and_empty_layouts_are_refused() {
        let l = Layout::builtin("numpad").unwrap();
        for bad in [
            PrintParams::at_dpi(0.0),
            PrintParams {
                outline_mm: 0.0,
                ..PrintParams::default()
            },
            PrintParams {
                border_mm: f64::NAN,
                ..PrintParams::default()
            },
        ] {
            assert!(render(&l, &bad).is_err(), "{bad:?}");
        }
        let e = render(&l, &PrintParams::at_dpi(1e6))
            .unwrap_err()
            .to_string();
        assert!(e.contains("lower the dpi"), "{e}");
        let empty = Layout::from_keys("none", vec![]);
        assert!(render(&empty, &PrintParams::default()).is_err());
    }

    #[test]
    fn phys_chunk_is_inserted_with_a_valid_crc() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        // A minimal PNG layout: signature, IHDR (13 bytes), IEND.
        let mut png = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
        let mut ihdr = 13u32.to_be_bytes().to_vec();
        ihdr.extend_from_slice(b"IHDR");
        ihdr.extend_from_slice(&[0, 0, 0, 1, 0, 0, 0, 1, 8, 0, 0, 0, 0]);
        let crc = crc32(&ihdr[4..]);
        ihdr.extend_from_slice(&crc.to_be_bytes());
        png.extend_from_slice(&ihdr);
        png.extend_from_slice(&[0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82]);
        let out = with_phys_chunk(&png, 300.0).unwrap();
        assert_eq!(out.len(), png.len() + 21);
        assert_eq!(&out[37..41], b"pHYs");
        // 300 dpi = 11811 pixels per metre.
        assert_eq!(u32::from_be_bytes(out[41..45].try_into().unwrap()), 11811);
        assert_eq!(out[49], 1);
        let crc = u32::from_be_bytes(out[50..54].try_into().unwrap());
        assert_eq!(crc, crc32(&out[37..50]));
        // Applying it twice replaces the chunk instead of adding a second one.
        assert_eq!(with_phys_chunk(&out, 300.0).unwrap(), out);
        assert!(with_phys_chunk(b"not a png", 300.0).is_none());
    }
}
