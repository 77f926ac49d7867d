//! Integral images: sum, squared sum and 45° tilted sum of an 8-bit image.
//!
//! For an image `I` of `w × h` pixels each table has `(w + 1) × (h + 1)` entries, laid out with a
//! caller-chosen row stride (so several pyramid levels can share one feature-offset table):
//!
//! - `sum(X, Y) = Σ_{x < X, y < Y} I(x, y)`
//! - `sq_sum(X, Y) = Σ_{x < X, y < Y} I(x, y)²`
//! - `tilted(X, Y) = Σ_{y < Y, |x − X + 1| ≤ Y − y − 1} I(x, y)` (OpenCV's definition: the
//!   triangle with its apex at pixel `(X − 1, Y − 1)` opening upwards).
//!
//! As in OpenCV's cascade code all three are stored in 32 bits and **wrap** on overflow (a
//! 640 × 480 image's squared sum exceeds `i32::MAX`). Differences of four corners are taken with
//! wrapping arithmetic, so any rectangle whose true sum fits in 32 bits comes out exact.

use stereotype_core::ImageView;

/// Which tables [`IntegralImages::compute`] fills.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Channels {
    /// Also compute the squared sum (needed for window variance normalisation).
    pub squared: bool,
    /// Also compute the 45° tilted sum (needed by tilted Haar features).
    pub tilted: bool,
}

/// Sum, squared-sum and tilted-sum tables of one image, with reusable storage.
#[derive(Clone, Debug, Default)]
pub struct IntegralImages {
    width: usize,
    height: usize,
    stride: usize,
    sum: Vec<i32>,
    sq_sum: Vec<u32>,
    tilted: Vec<i32>,
    // Scratch for the tilted table: running sums along the two diagonal directions.
    diag_a: Vec<i32>,
    diag_b: Vec<i32>,
}

impl IntegralImages {
    /// Empty tables; call [`compute`](Self::compute).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Width of the source image (the tables have one more column).
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the source image (the tables have one more row).
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Elements between the starts of two table rows (≥ `width + 1`).
    #[must_use]
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The sum table, row-major with [`stride`](Self::stride).
    #[must_use]
    pub fn sum(&self) -> &[i32] {
        &self.sum
    }

    /// The squared-sum table (empty unless requested).
    #[must_use]
    pub fn sq_sum(&self) -> &[u32] {
        &self.sq_sum
    }

    /// The tilted-sum table (empty unless requested).
    #[must_use]
    pub fn tilted(&self) -> &[i32] {
        &self.tilted
    }

    /// Sum of the pixels of the rectangle `x..x + w`, `y..y + h` (which must lie inside the
    /// image), from the sum table; `None` if it does not fit.
    #[must_use]
    pub fn rect_sum(&self, x: usize, y: usize, w: usize, h: usize) -> Option<i32> {
        if x + w > self.width || y + h > self.height {
            return None;
        }
        let s = self.stride;
        let t = &self.sum;
        Some(
            t[y * s + x]
                .wrapping_sub(t[y * s + x + w])
                .wrapping_sub(t[(y + h) * s + x])
                .wrapping_add(t[(y + h) * s + x + w]),
        )
    }

    /// Fills the tables for `img` with a row stride of `stride` elements (raised to
    /// `img.width() + 1` if smaller). Storage is reused from call to call.
    pub fn compute(&mut self, img: &ImageView<'_, u8>, stride: usize, channels: Channels) {
        let (w, h) = (img.width(), img.height());
        let stride = stride.max(w + 1);
        self.width = w;
        self.height = h;
        self.stride = stride;
        let len = (h + 1) * stride;
        resize_zeroed(&mut self.sum, len);
        if channels.squared {
            resize_zeroed(&mut self.sq_sum, len);
        } else {
            self.sq_sum.clear();
        }
        // Row 0 is all zeros; rows below accumulate the row prefix onto the row above.
        self.sum[..=w].fill(0);
        if channels.squared {
            self.sq_sum[..=w].fill(0);
        }
        for y in 0..h {
            let src = img.row(y);
            let (above, below) = self.sum.split_at_mut((y + 1) * stride);
            let above = &above[y * stride..y * stride + w + 1];
            let below = &mut below[..w + 1];
            below[0] = 0;
            let mut run = 0i32;
            for x in 0..w {
                run = run.wrapping_add(i32::from(src[x]));
                below[x + 1] = above[x + 1].wrapping_add(run);
            }
            if channels.squared {
                let (above, below) = self.sq_sum.split_at_mut((y + 1) * stride);
                let above = &above[y * stride..y * stride + w + 1];
                let below = &mut below[..w + 1];
                below[0] = 0;
                let mut run = 0u32;
                for x in 0..w {
                    let v = u32::from(src[x]);
                    run = run.wrapping_add(v * v);
                    below[x + 1] = above[x + 1].wrapping_add(run);
                }
            }
        }
        if channels.tilted {
            self.compute_tilted(img);
        } else {
            self.tilted.clear();
        }
    }

    /// The tilted table from two diagonal running sums of row prefixes.
    ///
    /// With `P_y(x) = Σ_{x' < x} I(x', y)` (clamped to `0..=w`), row `y < Y` contributes
    /// `P_y(X + Y − 1 − y) − P_y(X − Y + y)`. The first term is constant along anti-diagonals
    /// `k = X + Y − 1`, the second along diagonals `m = X − Y`; one running sum per diagonal
    /// gives every entry in O((w + h) · h).
    fn compute_tilted(&mut self, img: &ImageView<'_, u8>) {
        let (w, h) = (self.width, self.height);
        let stride = self.stride;
        resize_zeroed(&mut self.tilted, (h + 1) * stride);
        // k = X + Y − 1 ∈ [−1, w + h − 1] → index k + 1; m = X − Y ∈ [−h, w] → index m + h.
        let ndiag = w + h + 1;
        resize_zeroed(&mut self.diag_a, ndiag);
        resize_zeroed(&mut self.diag_b, ndiag);
        self.diag_a.fill(0);
        self.diag_b.fill(0);
        self.tilted[..=w].fill(0);
        let mut prefix = vec![0i32; w + 1];
        for yy in 1..=h {
            // Add row y = yy − 1 to every diagonal that table row yy reads.
            let y = yy - 1;
            let src = img.row(y);
            prefix[0] = 0;
            for x in 0..w {
                prefix[x + 1] = prefix[x].wrapping_add(i32::from(src[x]));
            }
            let p = |x: isize| -> i32 { prefix[x.clamp(0, w as isize) as usize] };
            // Anti-diagonal k: A_k(yy) = A_k(yy − 1) + P_y(k − y). Every k is updated each row
            // (k − y may be out of range; the clamp gives 0 or the full row).
            for (ki, a) in self.diag_a.iter_mut().enumerate() {
                let k = ki as isize - 1;
                *a = a.wrapping_add(p(k - y as isize));
            }
            for (mi, b) in self.diag_b.iter_mut().enumerate() {
                let m = mi as isize - h as isize;
                *b = b.wrapping_add(p(m + y as isize));
            }
            let row = &mut self.tilted[yy * stride..yy * stride + w + 1];
            for (xx, t) in row.iter_mut().enumerate() {
                let ki = xx + yy; // k + 1 = X + Y
                let mi = xx + h - yy; // m + h
                *t = self.diag_a[ki].wrapping_sub(self.diag_b[mi]);
            }
        }
    }
}

fn resize_zeroed<T: Copy + Default>(v: &mut Vec<T>, len: usize) {
    v.clear();
    v.resize(len, T::default());
}

#[cfg(test)]
mod tests {
    //! Each table is checked entry by entry against its definition summed directly (exact
    //! integers, so the tolerance is zero).
    use super::*;
    use stereotype_core::Image;

    fn brute_tilted(img: &Image<u8>, xx: usize, yy: usize) -> i64 {
        let mut s = 0i64;
        for y in 0..yy {
            for x in 0..img.width() {
                let d = (x as i64 - xx as i64 + 1).abs();
                if d < (yy - y) as i64 {
                    s += i64::from(*img.get(x, y).unwrap());
                }
            }
        }
        s
    }

    #[test]
    fn tables_match_their_definitions() {
        let img = stereotype_testkit::textured_gray(13, 9, 7);
        let mut ii = IntegralImages::new();
        ii.compute(
            &img.view(),
            20,
            Channels {
                squared: true,
                tilted: true,
            },
        );
        assert_eq!(ii.stride(), 20);
        for yy in 0..=9 {
            for xx in 0..=13 {
                let mut s = 0i64;
                let mut q = 0i64;
                for y in 0..yy {
                    for x in 0..xx {
                        let v = i64::from(*img.get(x, y).unwrap());
                        s += v;
                        q += v * v;
                    }
                }
                let i = yy * 20 + xx;
                assert_eq!(i64::from(ii.sum()[i]), s, "sum at {xx},{yy}");
                assert_eq!(i64::from(ii.sq_sum()[i]), q, "sq at {xx},{yy}");
                assert_eq!(
                    i64::from(ii.tilted()[i]),
                    brute_tilted(&img, xx, yy),
                    "tilted at {xx},{yy}"
                );
            }
        }
        assert_eq!(ii.rect_sum(2, 3, 4, 5), {
            let mut s = 0;
            for y in 3..8 {
                for x in 2..6 {
                    s += i32::from(*img.get(x, y).unwrap());
                }
            }
            Some(s)
        });
        assert_eq!(ii.rect_sum(10, 0, 4, 1), None);
    }

    #[test]
    fn squared_sum_wraps_but_window_differences_stay_exact() {
        // 300 × 300 white pixels: the full squared sum (5.85e9) overflows 32 bits.
        let img = Image::<u8>::filled(300, 300, 255);
        let mut ii = IntegralImages::new();
        ii.compute(
            &img.view(),
            0,
            Channels {
                squared: true,
                tilted: false,
            },
        );
        let s = ii.stride();
        let q = ii.sq_sum();
        let (x, y, w, h) = (250, 260, 24, 24);
        let v = q[y * s + x]
            .wrapping_sub(q[y * s + x + w])
            .wrapping_sub(q[(y + h) * s + x])
            .wrapping_add(q[(y + h) * s + x + w]);
        assert_eq!(v, 24 * 24 * 255 * 255);
        assert!(ii.tilted().is_empty());
    }
}
