//! Drawing for overlays: lines, circles, rectangles, filled polygons, 8×8 bitmap text and alpha
//! blending. Everything clips at the image border; coordinates may lie outside the image.

use crate::{ImageViewMut, Pixel, Rgb8};

/// Pixels that can be mixed with a colour at an opacity (for [`blend_pixel`] and overlays).
pub trait Blend: Pixel {
    /// `self · (1 − alpha) + over · alpha`, rounded; `alpha` is clamped to `[0, 1]`.
    fn blend(self, over: Self, alpha: f32) -> Self;
}
impl Blend for u8 {
    fn blend(self, over: Self, alpha: f32) -> Self {
        let a = alpha.clamp(0.0, 1.0);
        (f32::from(self) * (1.0 - a) + f32::from(over) * a).round() as u8
    }
}
impl Blend for Rgb8 {
    fn blend(self, over: Self, alpha: f32) -> Self {
        [
            self[0].blend(over[0], alpha),
            self[1].blend(over[1], alpha),
            self[2].blend(over[2], alpha),
        ]
    }
}
impl Blend for f32 {
    fn blend(self, over: Self, alpha: f32) -> Self {
        let a = alpha.clamp(0.0, 1.0);
        self * (1.0 - a) + over * a
    }
}

/// Sets pixel `(x, y)` if it lies inside the image.
#[inline]
pub fn put<P: Pixel>(img: &mut ImageViewMut<'_, P>, x: i64, y: i64, color: P) {
    if x >= 0
        && y >= 0
        && let Some(p) = img.get_mut(x as usize, y as usize)
    {
        *p = color;
    }
}

/// Mixes `color` into pixel `(x, y)` with opacity `alpha`, if the pixel lies inside the image.
#[inline]
pub fn blend_pixel<P: Blend>(img: &mut ImageViewMut<'_, P>, x: i64, y: i64, color: P, alpha: f32) {
    if x >= 0
        && y >= 0
        && let Some(p) = img.get_mut(x as usize, y as usize)
    {
        *p = p.blend(color, alpha);
    }
}

/// A one-pixel line from `(x0, y0)` to `(x1, y1)` (Bresenham), both ends included.
pub fn line<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (x0, y0): (i64, i64),
    (x1, y1): (i64, i64),
    color: P,
) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    // A line longer than any image is clipped by the per-pixel check; bound the walk anyway.
    let limit = (dx - dy + 1).min(1 << 24);
    for _ in 0..limit {
        put(img, x, y, color);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// A line `thickness` pixels wide (a run of filled discs along the Bresenham line).
pub fn thick_line<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    a: (i64, i64),
    b: (i64, i64),
    thickness: u32,
    color: P,
) {
    if thickness <= 1 {
        return line(img, a, b, color);
    }
    let r = i64::from(thickness) / 2;
    let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).clamp(1, 1 << 16);
    for i in 0..=n {
        let x = a.0 + (b.0 - a.0) * i / n;
        let y = a.1 + (b.1 - a.1) * i / n;
        filled_circle(img, (x, y), r, color);
    }
}

/// The outline of a circle of `radius` pixels around `center` (midpoint algorithm).
pub fn circle<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (cx, cy): (i64, i64),
    radius: i64,
    color: P,
) {
    let (mut x, mut y, mut err) = (radius, 0i64, 1 - radius);
    while x >= y {
        for (px, py) in [
            (x, y),
            (y, x),
            (-y, x),
            (-x, y),
            (-x, -y),
            (-y, -x),
            (y, -x),
            (x, -y),
        ] {
            put(img, cx + px, cy + py, color);
        }
        y += 1;
        if err < 0 {
            err += 2 * y + 1;
        } else {
            x -= 1;
            err += 2 * (y - x) + 1;
        }
    }
}

/// A filled disc: every pixel whose centre is within `radius` of `center`.
pub fn filled_circle<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (cx, cy): (i64, i64),
    radius: i64,
    color: P,
) {
    let r = radius.max(0);
    for dy in -r..=r {
        let half = ((r * r - dy * dy) as f64).sqrt() as i64;
        hspan(img, cx - half, cx + half, cy + dy, color);
    }
}

fn hspan<P: Pixel>(img: &mut ImageViewMut<'_, P>, x0: i64, x1: i64, y: i64, color: P) {
    if y < 0 || y >= img.height() as i64 {
        return;
    }
    let x0 = x0.max(0);
    let x1 = x1.min(img.width() as i64 - 1);
    if x1 < x0 {
        return;
    }
    img.row_mut(y as usize)[x0 as usize..=x1 as usize].fill(color);
}

/// The outline of the rectangle with corners `(x, y)` and `(x + w − 1, y + h − 1)`.
pub fn rectangle<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (x, y): (i64, i64),
    (w, h): (i64, i64),
    color: P,
) {
    if w <= 0 || h <= 0 {
        return;
    }
    let (x1, y1) = (x + w - 1, y + h - 1);
    line(img, (x, y), (x1, y), color);
    line(img, (x, y1), (x1, y1), color);
    line(img, (x, y), (x, y1), color);
    line(img, (x1, y), (x1, y1), color);
}

/// A filled rectangle.
pub fn filled_rectangle<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (x, y): (i64, i64),
    (w, h): (i64, i64),
    color: P,
) {
    for yy in y..y + h.max(0) {
        hspan(img, x, x + w - 1, yy, color);
    }
}

/// A filled polygon (even–odd rule, sampled at pixel centres). Fewer than 3 vertices draw nothing.
pub fn filled_polygon<P: Pixel>(img: &mut ImageViewMut<'_, P>, vertices: &[(f64, f64)], color: P) {
    if vertices.len() < 3 {
        return;
    }
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(_, y) in vertices {
        ymin = ymin.min(y);
        ymax = ymax.max(y);
    }
    if !ymin.is_finite() || !ymax.is_finite() {
        return;
    }
    let y0 = ymin.ceil().max(0.0) as i64;
    let y1 = ymax.floor().min(img.height() as f64 - 1.0) as i64;
    let mut xs = Vec::with_capacity(vertices.len());
    for y in y0..=y1 {
        let yc = y as f64;
        xs.clear();
        for (i, &(ax, ay)) in vertices.iter().enumerate() {
            let (bx, by) = vertices[(i + 1) % vertices.len()];
            // Half-open rule so a vertex on the scanline is counted once.
            if (ay <= yc && by > yc) || (by <= yc && ay > yc) {
                xs.push(ax + (yc - ay) * (bx - ax) / (by - ay));
            }
        }
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            hspan(img, pair[0].ceil() as i64, pair[1].floor() as i64, y, color);
        }
    }
}

/// Width and height in pixels of `text` drawn by [`text`] at `scale`.
#[must_use]
pub fn text_size(text: &str, scale: u32) -> (usize, usize) {
    let s = scale.max(1) as usize;
    (text.chars().count() * 8 * s, 8 * s)
}

/// Draws `text` with an 8×8 bitmap font (the public-domain `font8x8` glyphs), top-left at
/// `(x, y)`, each font pixel a `scale`×`scale` block. Characters without a glyph draw as `?`.
pub fn text<P: Pixel>(
    img: &mut ImageViewMut<'_, P>,
    (x, y): (i64, i64),
    text: &str,
    scale: u32,
    color: P,
) {
    use font8x8::UnicodeFonts;
    let s = i64::from(scale.max(1));
    for (i, ch) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS
            .get(ch)
            .or_else(|| font8x8::LATIN_FONTS.get(ch))
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        let gx = x + i as i64 * 8 * s;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits >> col & 1 == 1 {
                    filled_rectangle(img, (gx + col * s, y + row as i64 * s), (s, s), color);
                }
            }
        }
    }
}

/// Blends `over` into `base` with opacity `alpha` wherever `mask` (same size) is true.
///
/// # Errors
/// [`crate::CoreError::SizeMismatch`] when the sizes differ.
pub fn blend_masked<P: Blend>(
    base: &mut ImageViewMut<'_, P>,
    over: &crate::ImageView<'_, P>,
    mask: Option<&crate::ImageView<'_, u8>>,
    alpha: f32,
) -> Result<(), crate::CoreError> {
    if base.size() != over.size() {
        return Err(crate::CoreError::SizeMismatch {
            what: "blend",
            a: base.size(),
            b: over.size(),
        });
    }
    if let Some(m) = mask
        && m.size() != base.size()
    {
        return Err(crate::CoreError::SizeMismatch {
            what: "blend mask",
            a: base.size(),
            b: m.size(),
        });
    }
    for y in 0..base.height() {
        let src = over.row(y);
        let m = mask.map(|m| m.row(y));
        for (x, d) in base.row_mut(y).iter_mut().enumerate() {
            if m.is_none_or(|m| m[x] != 0) {
                *d = d.blend(src[x], alpha);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Image;

    fn count(img: &Image<u8>) -> usize {
        img.rows().flatten().filter(|&&v| v != 0).count()
    }

    #[test]
    fn line_hits_both_ends_and_clips() {
        let mut img = Image::<u8>::new(10, 10);
        line(&mut img.view_mut(), (1, 1), (8, 5), 255);
        assert_eq!(img.get(1, 1), Some(&255));
        assert_eq!(img.get(8, 5), Some(&255));
        assert_eq!(count(&img), 8); // a line spans max(|dx|, |dy|) + 1 pixels
        line(&mut img.view_mut(), (-100, -100), (200, 200), 7);
        assert_eq!(img.get(9, 9), Some(&7));
    }

    #[test]
    fn filled_shapes_have_the_expected_area() {
        let mut img = Image::<u8>::new(40, 40);
        filled_rectangle(&mut img.view_mut(), (5, 5), (10, 4), 1);
        assert_eq!(count(&img), 40);
        let mut img = Image::<u8>::new(40, 40);
        // A square polygon with corners on pixel centres 10..=19 covers 10 × 10 pixels.
        filled_polygon(
            &mut img.view_mut(),
            &[(10.0, 10.0), (19.0, 10.0), (19.0, 19.0), (10.0, 19.0)],
            1,
        );
        assert_eq!(count(&img), 90); // the half-open rule leaves the bottom row out
        let mut img = Image::<u8>::new(41, 41);
        filled_circle(&mut img.view_mut(), (20, 20), 10, 1);
        let area = count(&img) as f64;
        assert!((area - std::f64::consts::PI * 100.0).abs() < 25.0, "{area}");
    }

    #[test]
    fn text_draws_glyph_pixels() {
        let mut img = Image::<u8>::new(16, 8);
        text(&mut img.view_mut(), (0, 0), "I", 1, 255);
        assert!(count(&img) > 5);
        assert_eq!(text_size("ab", 2), (32, 16));
    }

    #[test]
    fn blend_is_linear() {
        assert_eq!(0u8.blend(200, 0.5), 100);
        assert_eq!([0u8, 100, 200].blend([200, 100, 0], 0.25), [50, 100, 150]);
    }
}
