//! A picture of samples: a grid of cells, each the grey patch beside its height channel (turbo
//! colours, mid = no relief) over a caption with the label and the finger.

use stereotype_core::{Image, Rgb8, colormap::turbo, draw};

use crate::patch::{PressLabel, Sample};

fn label_color(l: PressLabel) -> Rgb8 {
    match l {
        PressLabel::Hover => [80, 160, 255],
        PressLabel::Rest => [255, 210, 60],
        PressLabel::Press => [255, 70, 60],
    }
}

/// Draws `samples` in a grid `cols` cells wide. Each cell is `2·s + 6` px wide and `s + 14`
/// px high for patches of side `s` (the first sample's); samples of another size are skipped.
#[must_use]
pub fn preview_grid(samples: &[Sample], cols: usize) -> Image<Rgb8> {
    let cols = cols.max(1);
    let s = samples.first().map_or(0, |x| x.patch.size());
    let (cw, ch) = (2 * s + 6, s + 14);
    let rows = samples.len().div_ceil(cols).max(1);
    let mut img = Image::filled(cols * cw, rows * ch, [24u8, 24, 24]);
    for (i, smp) in samples.iter().enumerate() {
        if !smp.patch.is_square(s) {
            continue;
        }
        let (ox, oy) = ((i % cols) * cw + 2, (i / cols) * ch + 2);
        for y in 0..s {
            let g = smp.patch.grey.row(y);
            let h = smp.patch.height.row(y);
            let row = img.row_mut(oy + y);
            for x in 0..s {
                row[ox + x] = [g[x]; 3];
                row[ox + s + 2 + x] = turbo(f32::from(h[x]) / 255.0);
            }
        }
        let c = label_color(smp.label);
        let caption = format!("{} {}", smp.label.name(), smp.finger);
        draw::text(
            &mut img.view_mut(),
            (ox as i64, (oy + s + 2) as i64),
            &caption,
            1,
            c,
        );
    }
    img
}
