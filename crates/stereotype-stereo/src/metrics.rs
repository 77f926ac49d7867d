//! Stereo accuracy over masks (Scharstein–Szeliski), with the protocol of
//! `shared/tools/opencv_stereo_eval.py`: a pixel counts when its ground truth is valid (finite);
//! bad-N counts it as bad when the output is invalid (NaN) or `|d − gt| > N`; "among output" uses
//! only pixels with an output; density is the share of valid-GT pixels with an output.
//! Percentages are in 0..=100.

use stereotype_core::{ImageView, Size};

use crate::error::StereoError;

/// Scores of one disparity map against ground truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoScores {
    /// % of valid-GT pixels bad at 0.5 px.
    pub bad0_5: f64,
    /// % bad at 1 px.
    pub bad1: f64,
    /// % bad at 2 px.
    pub bad2: f64,
    /// % bad at 4 px.
    pub bad4: f64,
    /// % bad at 2 px among non-occluded pixels (`None` without a mask).
    pub bad2_nonocc: Option<f64>,
    /// % of output pixels (with valid GT) off by more than 2 px.
    pub bad2_among_output: f64,
    /// % of valid-GT pixels with an output.
    pub density: f64,
    /// Mean |d − gt| over pixels with both, px.
    pub avg_abs_err: f64,
}

/// Scores `disp` against `gt`; `nonocc` (255 = non-occluded) adds `bad2_nonocc`.
///
/// # Errors
/// The three images differ in size.
pub fn score(
    disp: &ImageView<'_, f32>,
    gt: &ImageView<'_, f32>,
    nonocc: Option<&ImageView<'_, u8>>,
) -> Result<StereoScores, StereoError> {
    let same = |a: Size, b: Size, what| {
        if a == b {
            Ok(())
        } else {
            Err(StereoError::SizeMismatch {
                what,
                left: a,
                right: b,
            })
        }
    };
    same(disp.size(), gt.size(), "disparity/ground truth")?;
    if let Some(m) = nonocc {
        same(disp.size(), m.size(), "disparity/non-occluded mask")?;
    }
    let ths = [0.5f32, 1.0, 2.0, 4.0];
    let (mut n, mut bad, mut out, mut out_bad2) = (0u64, [0u64; 4], 0u64, 0u64);
    let (mut nn, mut nn_bad) = (0u64, 0u64);
    let mut abs_sum = 0f64;
    for y in 0..gt.height() {
        let (d, g) = (disp.row(y), gt.row(y));
        let m = nonocc.map(|m| m.row(y));
        for x in 0..g.len() {
            let gv = g[x];
            if !gv.is_finite() {
                continue;
            }
            n += 1;
            let dv = d[x];
            let has = dv.is_finite();
            let err = (dv - gv).abs();
            for (b, &t) in bad.iter_mut().zip(&ths) {
                *b += u64::from(!has || err > t);
            }
            if has {
                out += 1;
                out_bad2 += u64::from(err > 2.0);
                abs_sum += f64::from(err);
            }
            if m.is_some_and(|m| m[x] == 255) {
                nn += 1;
                nn_bad += u64::from(!has || err > 2.0);
            }
        }
    }
    let pct = |a: u64, b: u64| 100.0 * a as f64 / b.max(1) as f64;
    Ok(StereoScores {
        bad0_5: pct(bad[0], n),
        bad1: pct(bad[1], n),
        bad2: pct(bad[2], n),
        bad4: pct(bad[3], n),
        bad2_nonocc: nonocc.map(|_| pct(nn_bad, nn)),
        bad2_among_output: pct(out_bad2, out),
        density: pct(out, n),
        avg_abs_err: abs_sum / out.max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    //! Hand-counted cases.
    use super::*;
    use stereotype_core::Image;

    #[test]
    fn counts_match_hand_computation() {
        let gt = Image::from_vec(4, 1, vec![10.0, 10.0, 10.0, f32::NAN]).unwrap();
        let d = Image::from_vec(4, 1, vec![10.2, 13.0, f32::NAN, 1.0]).unwrap();
        let m = Image::from_vec(4, 1, vec![255u8, 0, 255, 255]).unwrap();
        let s = score(&d.view(), &gt.view(), Some(&m.view())).unwrap();
        assert!((s.bad2 - 200.0 / 3.0).abs() < 1e-9);
        assert!((s.bad0_5 - 200.0 / 3.0).abs() < 1e-9);
        assert!((s.density - 200.0 / 3.0).abs() < 1e-9);
        assert!((s.bad2_among_output - 50.0).abs() < 1e-9);
        assert!((s.bad2_nonocc.unwrap() - 50.0).abs() < 1e-9);
    }
}
