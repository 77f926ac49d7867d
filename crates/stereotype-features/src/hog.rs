//! Histogram of oriented gradients (Dalal & Triggs, CVPR 2005), reproducing
//! `cv::HOGDescriptor::compute` (OpenCV `hog.cpp`): optional √ gamma correction, centred
//! `[-1, 0, 1]` gradients with reflect-101 borders, unsigned orientation in `nbins` bins with
//! linear interpolation between the two nearest bin centres, trilinear spatial interpolation
//! into the cells of a block weighted by a Gaussian of σ = `(block_w + block_h) / 8` centred on
//! the block, and L2-Hys block normalisation (L2 with `+ 0.1·len` regularisation, clip at 0.2,
//! renormalise with `+ 1e-3`). Blocks are ordered column-major (x outer, y inner) and the cells
//! of a block likewise, as OpenCV's `HOGCache`.

use stereotype_core::{ImageView, Size};

use crate::FeaturesError;

/// Parameters of [`Hog`] (defaults: `cv::HOGDescriptor()`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HogParams {
    /// Detection window, pixels (64×128).
    pub win: Size,
    /// Block, pixels (16×16).
    pub block: Size,
    /// Block stride, pixels (8×8).
    pub block_stride: Size,
    /// Cell, pixels (8×8).
    pub cell: Size,
    /// Orientation bins over 0..180° (9).
    pub nbins: usize,
    /// Gaussian σ of the block weighting; `None` = `(block_w + block_h) / 8` (OpenCV's −1).
    pub win_sigma: Option<f32>,
    /// L2-Hys clipping threshold (0.2).
    pub l2hys_threshold: f32,
    /// √ gamma correction of the input (OpenCV default true).
    pub gamma_correction: bool,
}

impl Default for HogParams {
    fn default() -> Self {
        // cv::HOGDescriptor(): winSize(64,128), blockSize(16,16), blockStride(8,8),
        // cellSize(8,8), nbins 9, winSigma -1, L2Hys 0.2, gammaCorrection true.
        Self {
            win: Size::new(64, 128),
            block: Size::new(16, 16),
            block_stride: Size::new(8, 8),
            cell: Size::new(8, 8),
            nbins: 9,
            win_sigma: None,
            l2hys_threshold: 0.2,
            gamma_correction: true,
        }
    }
}

impl HogParams {
    /// Checks sizes and their relations (OpenCV `HOGDescriptor::checkDetectorSize` rules).
    ///
    /// # Errors
    /// [`FeaturesError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), FeaturesError> {
        let bad = |name, got: String, expected| {
            Err(FeaturesError::InvalidParam {
                name,
                got,
                expected,
            })
        };
        let z = |s: Size| s.width == 0 || s.height == 0;
        if z(self.cell) || z(self.block) || z(self.block_stride) || z(self.win) {
            return bad(
                "win/block/block_stride/cell",
                format!("{:?}", self),
                "non-zero sizes",
            );
        }
        if !self.block.width.is_multiple_of(self.cell.width)
            || !self.block.height.is_multiple_of(self.cell.height)
        {
            return bad("block", format!("{}", self.block), "a multiple of cell");
        }
        if self.win.width < self.block.width
            || self.win.height < self.block.height
            || !(self.win.width - self.block.width).is_multiple_of(self.block_stride.width)
            || !(self.win.height - self.block.height).is_multiple_of(self.block_stride.height)
        {
            return bad(
                "win",
                format!("{}", self.win),
                "block + k·block_stride in both axes",
            );
        }
        if !(1..=180).contains(&self.nbins) {
            return bad("nbins", self.nbins.to_string(), "in 1..=180");
        }
        if let Some(s) = self.win_sigma
            && !(s.is_finite() && s > 0.0)
        {
            return bad("win_sigma", s.to_string(), "finite and > 0");
        }
        if !(self.l2hys_threshold.is_finite() && self.l2hys_threshold > 0.0) {
            return bad(
                "l2hys_threshold",
                self.l2hys_threshold.to_string(),
                "finite and > 0",
            );
        }
        Ok(())
    }

    /// Descriptor length: blocks × cells per block × bins (3780 for the defaults).
    #[must_use]
    pub fn descriptor_len(&self) -> usize {
        let bx = (self.win.width - self.block.width) / self.block_stride.width + 1;
        let by = (self.win.height - self.block.height) / self.block_stride.height + 1;
        bx * by
            * (self.block.width / self.cell.width)
            * (self.block.height / self.cell.height)
            * self.nbins
    }
}

/// One pixel's contribution inside a block: up to four (cell histogram offset, weight) pairs.
#[derive(Clone, Copy, Debug, Default)]
struct PixelWeights {
    n: usize,
    ofs: [usize; 4],
    w: [f32; 4],
}

/// HOG extractor with its per-block weight table and gradient scratch.
#[derive(Debug)]
pub struct Hog {
    params: HogParams,
    table: Vec<PixelWeights>,
    mag: Vec<[f32; 2]>,
    bins: Vec<[u8; 2]>,
}

impl Hog {
    /// An extractor for `params`.
    ///
    /// # Errors
    /// From [`HogParams::validate`].
    pub fn new(params: HogParams) -> Result<Self, FeaturesError> {
        params.validate()?;
        let (bw, bh) = (params.block.width, params.block.height);
        let (ncx, ncy) = (bw / params.cell.width, bh / params.cell.height);
        let sigma = params.win_sigma.unwrap_or((bw + bh) as f32 / 8.0);
        let scale = 1.0 / (sigma * sigma * 2.0);
        let mut table = vec![PixelWeights::default(); bw * bh];
        for i in 0..bh {
            for j in 0..bw {
                let di = i as f32 - bh as f32 * 0.5;
                let dj = j as f32 - bw as f32 * 0.5;
                let g = (-(di * di + dj * dj) * scale).exp();
                let mut cx = (j as f32 + 0.5) / params.cell.width as f32 - 0.5;
                let mut cy = (i as f32 + 0.5) / params.cell.height as f32 - 0.5;
                let (x0, y0) = (cx.floor() as i64, cy.floor() as i64);
                cx -= x0 as f32;
                cy -= y0 as f32;
                let mut pw = PixelWeights::default();
                for (xx, wx) in [(x0, 1.0 - cx), (x0 + 1, cx)] {
                    for (yy, wy) in [(y0, 1.0 - cy), (y0 + 1, cy)] {
                        if xx >= 0 && yy >= 0 && (xx as usize) < ncx && (yy as usize) < ncy {
                            pw.ofs[pw.n] = (xx as usize * ncy + yy as usize) * params.nbins;
                            pw.w[pw.n] = wx * wy * g;
                            pw.n += 1;
                        }
                    }
                }
                table[i * bw + j] = pw;
            }
        }
        Ok(Self {
            params,
            table,
            mag: Vec::new(),
            bins: Vec::new(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> HogParams {
        self.params
    }

    /// The descriptor of the window whose top-left corner is `origin` (pixels); gradients use
    /// the real neighbours inside the image and reflect-101 at its border, as OpenCV on the
    /// same image.
    ///
    /// # Errors
    /// [`FeaturesError::ImageTooSmall`] when the window does not fit at `origin` or the image
    /// is narrower than 2 pixels.
    pub fn compute(
        &mut self,
        img: &ImageView<'_, u8>,
        origin: (usize, usize),
    ) -> Result<Vec<f32>, FeaturesError> {
        let p = self.params;
        let (w, h) = (img.width(), img.height());
        if origin.0 + p.win.width > w || origin.1 + p.win.height > h || w < 2 || h < 2 {
            return Err(FeaturesError::ImageTooSmall {
                size: img.size(),
                expected: "the window must fit at the origin",
            });
        }
        self.gradients(img, origin);
        let (ncx, ncy) = (p.block.width / p.cell.width, p.block.height / p.cell.height);
        let hist_len = ncx * ncy * p.nbins;
        let bx = (p.win.width - p.block.width) / p.block_stride.width + 1;
        let by = (p.win.height - p.block.height) / p.block_stride.height + 1;
        let mut out = vec![0f32; bx * by * hist_len];
        let ww = p.win.width;
        for j in 0..bx {
            for i in 0..by {
                let hist = &mut out[(j * by + i) * hist_len..][..hist_len];
                let (ox, oy) = (j * p.block_stride.width, i * p.block_stride.height);
                for yy in 0..p.block.height {
                    for xx in 0..p.block.width {
                        let k = (oy + yy) * ww + ox + xx;
                        let (m, b) = (self.mag[k], self.bins[k]);
                        let pw = &self.table[yy * p.block.width + xx];
                        for c in 0..pw.n {
                            let h = &mut hist[pw.ofs[c]..];
                            h[usize::from(b[0])] += m[0] * pw.w[c];
                            h[usize::from(b[1])] += m[1] * pw.w[c];
                        }
                    }
                }
                normalise_l2hys(hist, p.l2hys_threshold);
            }
        }
        Ok(out)
    }

    fn gradients(&mut self, img: &ImageView<'_, u8>, (x0, y0): (usize, usize)) {
        let p = self.params;
        let (w, h) = (img.width(), img.height());
        let lut: Vec<f32> = (0..256)
            .map(|i| {
                if p.gamma_correction {
                    (i as f32).sqrt()
                } else {
                    i as f32
                }
            })
            .collect();
        let n = p.win.width * p.win.height;
        self.mag.resize(n, [0.0; 2]);
        self.bins.resize(n, [0; 2]);
        let refl = |i: isize, n: usize| -> usize {
            let n = n as isize;
            let i = if i < 0 {
                -i
            } else if i >= n {
                2 * n - 2 - i
            } else {
                i
            };
            i as usize
        };
        let nb = p.nbins as i32;
        let angle_scale = p.nbins as f32 / std::f32::consts::PI;
        for y in 0..p.win.height {
            let gy = y0 + y;
            let (ru, rc, rd) = (
                img.row(refl(gy as isize - 1, h)),
                img.row(gy),
                img.row(refl(gy as isize + 1, h)),
            );
            for x in 0..p.win.width {
                let gx = x0 + x;
                let l = rc[refl(gx as isize - 1, w)];
                let r = rc[refl(gx as isize + 1, w)];
                let dx = lut[usize::from(r)] - lut[usize::from(l)];
                let dy = lut[usize::from(rd[gx])] - lut[usize::from(ru[gx])];
                let mag = (dx * dx + dy * dy).sqrt();
                let mut ang = dy.atan2(dx);
                if ang < 0.0 {
                    ang += std::f32::consts::TAU;
                }
                let mut a = ang * angle_scale - 0.5;
                let mut hidx = a.floor() as i32;
                a -= hidx as f32;
                let k = y * p.win.width + x;
                self.mag[k] = [mag * (1.0 - a), mag * a];
                if hidx < 0 {
                    hidx += nb;
                } else if hidx >= nb {
                    hidx -= nb;
                }
                let h1 = if hidx + 1 < nb { hidx + 1 } else { 0 };
                self.bins[k] = [hidx as u8, h1 as u8];
            }
        }
    }
}

fn normalise_l2hys(h: &mut [f32], thresh: f32) {
    let sum: f32 = h.iter().map(|v| v * v).sum();
    let scale = 1.0 / (sum.sqrt() + h.len() as f32 * 0.1);
    let mut sum2 = 0.0f32;
    for v in h.iter_mut() {
        *v = (*v * scale).min(thresh);
        sum2 += *v * *v;
    }
    let scale = 1.0 / (sum2.sqrt() + 1e-3);
    for v in h.iter_mut() {
        *v *= scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_length_and_validation() {
        assert_eq!(HogParams::default().descriptor_len(), 3780);
        assert!(
            Hog::new(HogParams {
                block: Size::new(12, 16),
                ..Default::default()
            })
            .is_err()
        );
        assert!(
            Hog::new(HogParams {
                win: Size::new(60, 128),
                ..Default::default()
            })
            .is_err()
        );
    }

    /// A constant image has no gradient: every value is 0 (0 / (0 + 3.6) then 0 / 1e-3).
    #[test]
    fn flat_image_gives_zero_descriptor() -> Result<(), FeaturesError> {
        let img = stereotype_core::Image::<u8>::filled(64, 128, 90);
        let d = Hog::new(HogParams::default())?.compute(&img.view(), (0, 0))?;
        assert_eq!(d.len(), 3780);
        assert!(d.iter().all(|&v| v == 0.0));
        Ok(())
    }
}
