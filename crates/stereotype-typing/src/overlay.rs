//! Annotated frames: keyboard outline, fingertips with height bars, pressed keys lit.

use stereotype_core::colormap::turbo;
use stereotype_core::{Image, Rect, Rgb8, draw};
use stereotype_layout::{Finger, Layout};

use crate::press::TipSample;
use crate::rectify::StereoGeometry;
use crate::register::KeyboardPose;
use crate::tips::Tip;

/// Draws onto `img`, the rectified left image region `roi`: the layout's keys (keys in
/// `held` filled), every detected tip (small grey ring) and every identified fingertip (a
/// finger-coloured disc, its name, and a bar whose length is the pad height, 1 px per mm).
#[allow(clippy::too_many_arguments)]
pub fn draw_overlay(
    img: &mut Image<Rgb8>,
    roi: Rect,
    geometry: &StereoGeometry,
    pose: &KeyboardPose,
    layout: &Layout,
    held: &[String],
    tips: &[Tip],
    samples: &[TipSample],
) {
    let (ox, oy) = (roi.x as f64, roi.y as f64);
    let to_px = |u: f64, v: f64| {
        geometry
            .project(&pose.to_camera(u, v, 0.0))
            .map(|(x, y, _)| (x - ox, y - oy))
    };
    let mut view = img.view_mut();
    for k in layout.keys() {
        let r = k.rect;
        let c: Vec<(f64, f64)> = [
            (r.u + 0.8, r.v + 0.8),
            (r.u + r.w - 0.8, r.v + 0.8),
            (r.u + r.w - 0.8, r.v + r.h - 0.8),
            (r.u + 0.8, r.v + r.h - 0.8),
        ]
        .iter()
        .filter_map(|&(u, v)| to_px(u, v))
        .collect();
        if c.len() < 4 {
            continue;
        }
        if held.contains(&k.code) {
            draw::filled_polygon(&mut view, &c, [255, 210, 40]);
        }
        for i in 0..4 {
            let (a, b) = (c[i], c[(i + 1) % 4]);
            draw::line(
                &mut view,
                (a.0.round() as i64, a.1.round() as i64),
                (b.0.round() as i64, b.1.round() as i64),
                [90, 200, 255],
            );
        }
    }
    for t in tips {
        let (x, y) = (t.left_px[0] - ox, t.left_px[1] - oy);
        draw::circle(
            &mut view,
            (x.round() as i64, y.round() as i64),
            4,
            [200, 200, 200],
        );
    }
    for s in samples.iter().filter(|s| s.valid) {
        let Some((x, y)) = to_px(s.pos_mm[0], s.pos_mm[1]) else {
            continue;
        };
        let color = turbo(s.finger.index() as f32 / 9.0);
        let (xi, yi) = (x.round() as i64, y.round() as i64);
        draw::filled_circle(&mut view, (xi, yi), 3, color);
        let bar = s.height_mm.clamp(-10.0, 40.0).round() as i64;
        draw::thick_line(&mut view, (xi + 6, yi), (xi + 6, yi - bar), 2, color);
        draw::text(
            &mut view,
            (xi - 6, yi + 6),
            &finger_name(s.finger),
            1,
            color,
        );
    }
}

fn finger_name(f: Finger) -> String {
    f.to_string()
}
