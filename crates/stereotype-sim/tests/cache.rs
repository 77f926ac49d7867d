//! The static-scene cache changes nothing: frames rendered through it are byte-identical to the
//! full tracer's ([`Simulator::without_cache`]) — tolerance zero, because the cached path runs the
//! same floating-point operations in the same order and only skips tests that provably cannot
//! hit. The frames are chosen to exercise every case the cache distinguishes: hands over the
//! keys with shadows, a key in the middle of its travel and held at the bottom, motion blur over
//! two instants, noise and JPEG, a flat printed keyboard, markers, and the hands out of view.

use stereotype_core::{Image, Rgb8};
use stereotype_sim::math::v3;
use stereotype_sim::scene::DynScene;
use stereotype_sim::{Scenario, Simulator};

fn same(a: &Image<Rgb8>, b: &Image<Rgb8>, what: &str) {
    assert_eq!((a.width(), a.height()), (b.width(), b.height()));
    let mut diff = 0;
    for (ra, rb) in a.rows().zip(b.rows()) {
        diff += ra.iter().zip(rb).filter(|(x, y)| x != y).count();
    }
    assert_eq!(diff, 0, "{what}: {diff} pixels differ");
}

fn pair(name: &str, w: usize, h: usize, seed: u64) -> (Simulator, Simulator) {
    let mut sc = Scenario::builtin(name).unwrap();
    sc.rig.width = w;
    sc.rig.height = h;
    sc.seconds = 2.0;
    let a = Simulator::new(&sc, Some(seed)).unwrap();
    let b = Simulator::new(&sc, Some(seed)).unwrap().without_cache();
    (a, b)
}

/// Frames of the clip: one mid-descent of the first press, one at its bottom, one mid-hold of
/// the second press, the first frame.
fn frames(sim: &Simulator) -> Vec<usize> {
    let fps = sim.scenario.rig.fps;
    let at = |t: f64| ((t * fps).round() as usize).min(sim.frames - 1);
    let p = &sim.plan.presses;
    let mut f = vec![
        0,
        at(0.5 * (p[0].t_contact + p[0].t_bottom)),
        at(p[0].t_bottom),
    ];
    if let Some(q) = p.get(1) {
        f.push(at(0.5 * (q.t_bottom + q.t_release_start)));
    }
    f
}

#[test]
fn cached_frames_equal_full_frames_quickstart() {
    let (a, b) = pair("quickstart", 240, 180, 7);
    for i in frames(&a) {
        let (fa, fb) = (a.render(i), b.render(i));
        same(&fa.left, &fb.left, &format!("quickstart left {i}"));
        same(&fa.right, &fb.right, &format!("quickstart right {i}"));
    }
}

#[test]
fn cached_frames_equal_full_frames_blur_noise_jpeg_and_printed() {
    for name in ["noisy-webcam", "printed-keyboard"] {
        let (a, b) = pair(name, 200, 150, 3);
        for i in frames(&a).into_iter().skip(2).take(1) {
            let (fa, fb) = (a.render(i), b.render(i));
            same(&fa.left, &fb.left, &format!("{name} left {i}"));
            same(&fa.right, &fb.right, &format!("{name} right {i}"));
        }
    }
}

#[test]
fn cached_states_equal_full_states_with_markers_and_keys_down() {
    let (a, b) = pair("quickstart", 200, 150, 5);
    let i = 30;
    let st = a.state_at(a.frame_time(i));
    // Every fifth key held down, markers over the keyboard, no hands.
    let depth: Vec<f64> = (0..st.key_depth.len())
        .map(|k| if k % 5 == 0 { 4.0 } else { 0.0 })
        .collect();
    let mut keys = DynScene::new(depth, &[]);
    keys.markers = vec![(v3(60.0, 40.0, -5.0), 8.0), (v3(150.0, 70.0, -20.0), 12.0)];
    for (what, s) in [("hands", st), ("keys and markers", keys)] {
        let (la, ra) = a.render_state(i, &s);
        let (lb, rb) = b.render_state(i, &s);
        same(&la, &lb, &format!("{what} left"));
        same(&ra, &rb, &format!("{what} right"));
    }
}
