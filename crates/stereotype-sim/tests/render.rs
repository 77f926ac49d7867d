//! End-to-end checks of the renderer against its own exact ground truth.
//!
//! Tolerances:
//!   Windows are kept only where every pixel lies on the desk plane and is visible in both
//!   views (left–right consistent truth).
//! - Marker centroids vs projected fingertips: 0.3 px (hands hidden so nothing occludes them). A sphere of radius r at depth Z projects
//!   to an ellipse whose centre is off the projected centre by about (r/Z)²·|x − c| ≈ 0.1 px here
//!   (r ≈ 9 mm, Z ≈ 450 mm, |x − c| < 200 px); coverage is measured exactly (gamma 1, no noise,
//!   16 samples per pixel quantise it to 1/16), the rest is 8-bit rounding.
//! - Disparity of the rendered rectified pair vs the exact `f·B/Z`: the 0.05 px for
//!   every window (measured max 0.011 px, median 0.005 px over 33 windows).
//!   Sub-pixel matching is Lucas–Kanade with an affine disparity model on 21×21 windows of pure
//!   desk texture: a plane's disparity is exactly affine in a rectified pair, so the fit is
//!   unbiased and what remains is the renderer's sampling (16 samples per pixel) and 8-bit
//!   rounding. Two things had to go for the bound to hold (docs/algorithms/sim.md, "Disparity
//!   ground truth"): bilinear interpolation of the right image, which pixel-locks sub-pixel
//!   matches on near-Nyquist texture (errors of 0.06–0.18 px in 5 of 33 windows; windowed
//!   sinc interpolation brings them under 0.065 px), and a desk grain fine enough to alias at
//!   the far edge (texture scale 14 → 18 mm brings the last one to 0.011 px). Neither shadows
//!   (lighting off: same errors), nor the soft-shadow sampling (hard light: same), nor the
//!   samples per pixel (64 instead of 16: same) changed the outliers, so the renderer's ground
//!   truth and its pixel-centre convention are right.
//! - Determinism: byte equality.

use stereotype_core::{Image, Rgb8};
use stereotype_sim::math::v3;
use stereotype_sim::scene::DynScene;
use stereotype_sim::{Scenario, Simulator};

fn small(w: usize, h: usize) -> Scenario {
    let mut sc = Scenario::builtin("quickstart").unwrap();
    sc.rig.width = w;
    sc.rig.height = h;
    sc.seconds = 1.0;
    sc
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

#[test]
fn same_seed_same_bytes_on_one_and_two_threads() {
    let mut sc = small(120, 90);
    sc.sensor.jpeg_quality = 80;
    let sim = Simulator::new(&sc, Some(11)).unwrap();
    let a = pool(1).install(|| sim.render(40));
    let b = pool(2).install(|| sim.render(40));
    assert_eq!(a.left.as_slice(), b.left.as_slice());
    assert_eq!(a.right.as_slice(), b.right.as_slice());
    let sim2 = Simulator::new(&sc, Some(11)).unwrap();
    let c = pool(2).install(|| sim2.render(40));
    assert_eq!(a.left.as_slice(), c.left.as_slice());
    // Another seed changes the noise (and the typing).
    let sim3 = Simulator::new(&sc, Some(12)).unwrap();
    let d = sim3.render(40);
    assert_ne!(a.left.as_slice(), d.left.as_slice());
}

fn coverage(
    with: &Image<Rgb8>,
    without: &Image<Rgb8>,
    cx: f64,
    cy: f64,
    r: i64,
) -> Option<(f64, f64, f64)> {
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in (cy as i64 - r)..=(cy as i64 + r) {
        for x in (cx as i64 - r)..=(cx as i64 + r) {
            if x < 0 || y < 0 {
                return None;
            }
            let (a, b) = (
                with.get(x as usize, y as usize)?,
                without.get(x as usize, y as usize)?,
            );
            // Marker = 255 in linear light (gamma 1): v = c·255 + (1 − c)·bg per channel; use
            // the channel with the most headroom.
            let k = (0..3).max_by_key(|&k| 255 - i32::from(b[k])).unwrap_or(0);
            let room = 255.0 - f64::from(b[k]);
            if room < 40.0 {
                continue;
            }
            let c = ((f64::from(a[k]) - f64::from(b[k])) / room).clamp(0.0, 1.0);
            sw += c;
            sx += c * x as f64;
            sy += c * y as f64;
        }
    }
    (sw > 5.0).then(|| (sx / sw, sy / sw, sw))
}

#[test]
fn projected_fingertips_agree_with_rendered_markers() {
    let mut sc = small(320, 240);
    sc.sensor.gamma = 1.0;
    sc.sensor.spp = 16;
    sc.lighting.exposure = 0.6;
    let sim = Simulator::new(&sc, Some(5)).unwrap();
    let frame = 45;
    let truth = sim.truth(frame);
    // Hands hidden, so nothing occludes a marker: what is checked is the projection chain
    // (keyboard → camera poses → distortion) of the truth against the renderer's rays.
    let empty = DynScene::new(sim.state_at(sim.frame_time(frame)).key_depth, &[]);
    let (bl, br) = sim.render_state(frame, &empty);
    let mut checked = 0;
    for tip in &truth.fingertips {
        let p = v3(tip.kb_mm[0], tip.kb_mm[1], tip.kb_mm[2]);
        let mut st = empty.clone();
        st.markers = vec![(p, 8.0)];
        let (ml, mr) = sim.render_state(frame, &st);
        for (img, bg, px) in [(&ml, &bl, tip.left_px), (&mr, &br, tip.right_px)] {
            let Some([x, y]) = px else { continue };
            let Some((mx, my, area)) = coverage(img, bg, x, y, 14) else {
                continue;
            };
            let err = (mx - x).hypot(my - y);
            assert!(
                err < 0.3,
                "{}: marker at ({mx:.2}, {my:.2}), truth ({x:.2}, {y:.2}), area {area:.0}",
                tip.finger
            );
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} views checked");
}

fn gray(img: &Image<Rgb8>) -> Image<f32> {
    img.map(|p| 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
}

/// The right image at `(x, y)` by windowed-sinc interpolation along the row (14 taps, a sinc
/// window of 7 px; indices clamped at the borders). Bilinear interpolation is not good enough
/// here: on texture with energy near the Nyquist rate it biases sub-pixel matches toward whole
/// pixels ("pixel locking") by up to 0.18 px, which is the matcher's error, not the renderer's.
fn interp(img: &Image<f32>, x: f64, y: usize) -> f32 {
    let x0 = x.floor();
    let t = x - x0;
    let i = x0 as isize;
    let r = img.row(y);
    let sinc = |z: f64| {
        if z.abs() < 1e-9 {
            1.0
        } else {
            let a = std::f64::consts::PI * z;
            a.sin() / a
        }
    };
    let (mut v, mut ws) = (0.0, 0.0);
    for j in -6..=7isize {
        let s = t - j as f64;
        let w = sinc(s) * sinc(s / 7.0);
        v += f64::from(r[(i + j).clamp(0, r.len() as isize - 1) as usize]) * w;
        ws += w;
    }
    (v / ws) as f32
}

/// Lucas–Kanade refinement of the disparity at (x, y) with an affine disparity model over the
/// window, `d(x', y') = d0 + a·(x' − x) + b·(y' − y)` (exact for a plane in a rectified pair);
/// returns `d0`.
fn lk(l: &Image<f32>, r: &Image<f32>, x: usize, y: usize, d0: f64, half: usize) -> f64 {
    let mut p = [d0, 0.0, 0.0];
    for _ in 0..30 {
        let mut h = [[0.0f64; 3]; 3];
        let mut g = [0.0f64; 3];
        for yy in y - half..=y + half {
            for xx in x - half..=x + half {
                let (dx, dy) = (xx as f64 - x as f64, yy as f64 - y as f64);
                let d = p[0] + p[1] * dx + p[2] * dy;
                let xr = xx as f64 - d;
                let rv = f64::from(interp(r, xr, yy));
                let gx = 0.5 * f64::from(interp(r, xr + 1.0, yy) - interp(r, xr - 1.0, yy));
                let e = f64::from(l.row(yy)[xx]) - rv;
                // ∂(L − R(x − d))/∂p = gx · [1, dx, dy].
                let j = [gx, gx * dx, gx * dy];
                for i in 0..3 {
                    g[i] += j[i] * e;
                    for k in 0..3 {
                        h[i][k] += j[i] * j[k];
                    }
                }
            }
        }
        let step = solve3(h, g.map(|v| -v));
        for i in 0..3 {
            p[i] += step[i];
        }
        if step[0].abs() < 1e-6 {
            break;
        }
    }
    p[0]
}

fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    let mut out = [0.0; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let mut mi = m;
        for r in 0..3 {
            mi[r][i] = b[r];
        }
        *o = det(&mi) / d;
    }
    out
}

#[test]
fn rendered_disparity_matches_rectified_truth() {
    let mut sc = small(320, 240);
    sc.typist.start_delay_s = 5.0; // hands stay at rest, far from the windows below
    // Texture band-limited for the pixel grid: at the far edge of the desk 1 px ≈ 2 mm, and
    // the finest noise octave has cells of 0.35 × scale; at 14 mm (2.5 px cells) it aliases,
    // which no matcher can undo (0.06 px left at the far corner even with sinc interpolation).
    sc.desk.texture_scale_mm = 18.0;
    let sim = Simulator::new(&sc, Some(2)).unwrap();
    let rf = sim.render_rectified(0, 16);
    let (l, r) = (gray(&rf.left), gray(&rf.right));
    let rect = sim.rectification();
    let kb_from_left = sim.cam_from_kb.inverse();
    let half = 10;
    let mut errs = Vec::new();
    for y in (20..220).step_by(24) {
        for x in (40..300).step_by(26) {
            // Only windows of pure desk: finite truth everywhere, and smooth (a plane).
            let mut lo = f32::INFINITY;
            let mut hi = f32::NEG_INFINITY;
            for yy in y - half - 1..=y + half + 1 {
                for xx in x - half - 1..=x + half + 1 {
                    let v = rf.disparity.row(yy)[xx];
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            let gt = f64::from(rf.disparity.row(y)[x]);
            if !lo.is_finite() || !hi.is_finite() || x as f64 - gt < half as f64 + 3.0 {
                continue;
            }
            // Desk only (textured): the window's corners and centre back-project onto the desk
            // plane Z = 17 mm (cap 7 mm + case 10 mm below the key tops).
            let window: Vec<(usize, usize)> = (y - half..=y + half)
                .flat_map(|py| (x - half - 2..=x + half + 2).map(move |px| (px, py)))
                .collect();
            let on_desk = window.iter().all(|&(px, py)| {
                let dd = f64::from(rf.disparity.row(py)[px]);
                let z = rect.f * rect.baseline / dd;
                let pr = v3(
                    (px as f64 - rect.cx) * z / rect.f,
                    (py as f64 - rect.cy) * z / rect.f,
                    z,
                );
                let pk = kb_from_left.apply(rect.r1.transpose() * pr);
                (pk.z - 17.0).abs() < 0.2
            });
            // Visible in both views: the right image's own truth at x − d agrees (no occlusion).
            let consistent = window.iter().all(|&(px, py)| {
                let dd = rf.disparity.row(py)[px];
                let xr = (px as f32 - dd).round();
                xr >= 0.0 && (rf.disparity_right.row(py)[xr as usize] - dd).abs() < 0.2
            });
            if !on_desk || !consistent {
                continue;
            }
            let d = lk(&l, &r, x, y, gt.round(), half);

            errs.push((d - gt).abs());
        }
    }
    assert!(errs.len() >= 20, "only {} windows", errs.len());
    errs.sort_by(f64::total_cmp);
    let n = errs.len();
    let (median, p80, max) = (errs[n / 2], errs[n * 8 / 10], errs[n - 1]);
    // The bound holds for every window (measured: median 0.005, max 0.011 px).
    assert!(
        median < 0.01,
        "median disparity error {median:.4} px over {n} windows"
    );
    assert!(p80 < 0.02, "80th percentile {p80:.4} px over {n} windows");
    assert!(
        max < 0.05,
        "max disparity error {max:.4} px over {n} windows"
    );
}

/// A pressed key's top moves down by exactly its travel: the depth of the pixel-centre ray
/// through the key top matches the analytic intersection with the plane Z = 0 (up) and
/// Z = travel (pressed) to 1e-3 mm (f32 ray tables: about 3e-5 mm at 450 mm).
#[test]
fn a_pressed_key_moves_by_its_travel() {
    let sc = small(160, 120);
    let sim = Simulator::new(&sc, Some(3)).unwrap();
    let ki = sim
        .layout
        .keys()
        .iter()
        .position(|k| k.code == "KeyG")
        .unwrap();
    let key = &sim.layout.keys()[ki];
    let n = sim.layout.keys().len();
    let kb_from_cam = sim.cam_from_kb.inverse();
    let p0 = v3(key.center().0, key.center().1, 0.0);
    let (px, py) = sim.rig.left.project(sim.cam_from_kb.apply(p0)).unwrap();
    let (px, py) = (px.round(), py.round());
    let (x, y) = sim.rig.left.unproject(px, py).unwrap();
    let dir = kb_from_cam.r * v3(x, y, 1.0);
    for (depth, z0) in [(0.0, 0.0), (4.0, 4.0)] {
        let mut kd = vec![0.0; n];
        kd[ki] = depth;
        let st = DynScene::new(kd, &[]);
        let mut img = Image::<f32>::new(160, 120);
        sim.depth_of_state(&st, &mut img);
        let got = f64::from(img.row(py as usize)[px as usize]);
        let want = (z0 - kb_from_cam.t.z) / dir.z;
        assert!(
            (got - want).abs() < 1e-3,
            "travel {depth}: depth {got} vs {want}"
        );
    }
    // And the renderer's own plan drives it: mid-hold of a press the key is down by 4 mm.
    let p = &sim.plan.presses[0];
    let t = 0.5 * (p.t_bottom + p.t_release_start);
    assert_eq!(sim.state_at(t).key_depth[p.key_index], 4.0);
}
