//! The recording folder (DESIGN.md §3): `rig.yaml` (OpenCV FileStorage YAML), `frames.csv`
//! (`index,timestamp_ns`), `left/NNNNNN.png`, `right/NNNNNN.png`, `layout.json` and
//! `truth.json`; optional dense ground truth under `truth/`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use stereotype_core::colormap::{ColorRange, colorize_disparity};
use stereotype_core::{Image, Rgb8, io};

use crate::SimError;
use crate::camera::{Camera, Rig};
use crate::math::{M3, Pose};
use crate::scenario::Scenario;
use crate::sim::{FrameTruth, Simulator};

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_text(path: &Path, text: &str) -> Result<(), SimError> {
    std::fs::write(path, text).map_err(io_err(path))
}

fn matrix(out: &mut String, name: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(
        out,
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d"
    );
    let vals: Vec<String> = data.iter().map(|v| format!("{v:.17e}")).collect();
    let _ = writeln!(out, "   data: [ {} ]", vals.join(", "));
}

fn flat3(m: &M3) -> Vec<f64> {
    m.0.iter().flatten().copied().collect()
}

/// The rig as OpenCV FileStorage YAML (`K1 D1 K2 D2 R T E F R1 R2 P1 P2 Q`, `image_width`,
/// `image_height`), readable by `cv2.FileStorage`.
#[must_use]
pub fn rig_yaml(rig: &Rig) -> String {
    let rect = rig.rectify();
    let mut s = String::from("%YAML:1.0\n---\n");
    let _ = writeln!(
        s,
        "image_width: {}\nimage_height: {}",
        rig.left.width, rig.left.height
    );
    let k = |c: &Camera| c.k().iter().flatten().copied().collect::<Vec<_>>();
    matrix(&mut s, "K1", 3, 3, &k(&rig.left));
    matrix(&mut s, "D1", 1, 5, &rig.left.dist);
    matrix(&mut s, "K2", 3, 3, &k(&rig.right));
    matrix(&mut s, "D2", 1, 5, &rig.right.dist);
    matrix(&mut s, "R", 3, 3, &flat3(&rig.right_from_left.r));
    matrix(&mut s, "T", 3, 1, &rig.right_from_left.t.to_array());
    matrix(&mut s, "E", 3, 3, &flat3(&rig.essential()));
    matrix(&mut s, "F", 3, 3, &flat3(&rig.fundamental()));
    matrix(&mut s, "R1", 3, 3, &flat3(&rect.r1));
    matrix(&mut s, "R2", 3, 3, &flat3(&rect.r2));
    matrix(
        &mut s,
        "P1",
        3,
        4,
        &rect.p1().iter().flatten().copied().collect::<Vec<_>>(),
    );
    matrix(
        &mut s,
        "P2",
        3,
        4,
        &rect.p2().iter().flatten().copied().collect::<Vec<_>>(),
    );
    matrix(
        &mut s,
        "Q",
        4,
        4,
        &rect.q().iter().flatten().copied().collect::<Vec<_>>(),
    );
    s
}

#[derive(Serialize)]
struct PoseJson {
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t_mm: [f64; 3],
}

impl From<&Pose> for PoseJson {
    fn from(p: &Pose) -> Self {
        PoseJson {
            r: p.r.0,
            t_mm: p.t.to_array(),
        }
    }
}

#[derive(Serialize)]
struct PressJson {
    code: String,
    label: String,
    finger: String,
    contact_ms: f64,
    bottom_ms: f64,
    release_ms: f64,
    contact_frame: usize,
    release_frame: usize,
}

#[derive(Serialize)]
struct DenseJson {
    frame: usize,
    depth: Option<String>,
    rectified_left: Option<String>,
    rectified_right: Option<String>,
    disparity: Option<String>,
}

#[derive(Serialize)]
struct Truth<'a> {
    version: u32,
    scenario: &'a Scenario,
    seed: u64,
    fps: f64,
    image_size: [usize; 2],
    rig: RigJson,
    keyboard: KeyboardJson,
    fingers: Vec<String>,
    text: &'a str,
    intended_text: &'a str,
    presses: Vec<PressJson>,
    frames: &'a [FrameTruth],
    dense: Vec<DenseJson>,
}

#[derive(Serialize)]
struct RigJson {
    left: Camera,
    right: Camera,
    right_from_left: PoseJson,
    baseline_mm: f64,
    rectified: RectJson,
}

#[derive(Serialize)]
struct RectJson {
    #[serde(rename = "R1")]
    r1: [[f64; 3]; 3],
    #[serde(rename = "R2")]
    r2: [[f64; 3]; 3],
    f_px: f64,
    cx: f64,
    cy: f64,
    baseline_mm: f64,
}

#[derive(Serialize)]
struct KeyboardJson {
    layout: String,
    cam_from_keyboard: PoseJson,
    printed: bool,
    travel_mm: f64,
    key_top_z_mm: f64,
    desk_z_mm: f64,
}

/// What to write besides the frames.
#[derive(Clone, Debug, Default)]
pub struct WriteOptions {
    /// Frames whose left depth map is written (`truth/depth_NNNNNN.pfm`, mm).
    pub depth_frames: Vec<usize>,
    /// Frames whose rectified pair and exact disparity are written (`truth/rect_left_NNNNNN.png`,
    /// `truth/rect_right_NNNNNN.png`, `truth/disp_NNNNNN.pfm`).
    pub rectified_frames: Vec<usize>,
    /// Samples per pixel for the rectified pairs (default 16 when 0).
    pub rectified_spp: usize,
}

/// Writes the whole recording into `dir` (which must exist), calling `progress(done, total)`
/// after each frame.
///
/// # Errors
/// Any file that cannot be written.
pub fn write(
    sim: &Simulator,
    dir: &Path,
    opts: &WriteOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(), SimError> {
    for sub in ["left", "right"] {
        let p = dir.join(sub);
        std::fs::create_dir_all(&p).map_err(io_err(&p))?;
    }
    write_text(&dir.join("rig.yaml"), &rig_yaml(&sim.rig))?;
    write_text(&dir.join("layout.json"), &sim.layout.to_json())?;
    let mut csv = String::from("index,timestamp_ns\n");
    let mut frames = Vec::with_capacity(sim.frames);
    let mut dense = Vec::new();
    let truth_dir = dir.join("truth");
    if !opts.depth_frames.is_empty() || !opts.rectified_frames.is_empty() {
        std::fs::create_dir_all(&truth_dir).map_err(io_err(&truth_dir))?;
    }
    let (w, h) = (sim.rig.left.width, sim.rig.left.height);
    for i in 0..sim.frames {
        let want_depth = opts.depth_frames.contains(&i);
        let mut depth = want_depth.then(|| Image::<f32>::new(w, h));
        let f = sim.render_with(i, &[], depth.as_mut());
        io::save(dir.join(format!("left/{i:06}.png")), &f.left.view())?;
        io::save(dir.join(format!("right/{i:06}.png")), &f.right.view())?;
        let _ = writeln!(csv, "{i},{}", f.truth.t_ns);
        let mut dj = DenseJson {
            frame: i,
            depth: None,
            rectified_left: None,
            rectified_right: None,
            disparity: None,
        };
        if let Some(d) = &depth {
            let name = format!("truth/depth_{i:06}.pfm");
            io::write_pfm(dir.join(&name), &d.view())?;
            dj.depth = Some(name);
        }
        if opts.rectified_frames.contains(&i) {
            let spp = if opts.rectified_spp == 0 {
                16
            } else {
                opts.rectified_spp
            };
            let r = sim.render_rectified(i, spp);
            let (l, rr, dd) = (
                format!("truth/rect_left_{i:06}.png"),
                format!("truth/rect_right_{i:06}.png"),
                format!("truth/disp_{i:06}.pfm"),
            );
            io::save(dir.join(&l), &r.left.view())?;
            io::save(dir.join(&rr), &r.right.view())?;
            io::write_pfm(dir.join(&dd), &r.disparity.view())?;
            dj.rectified_left = Some(l);
            dj.rectified_right = Some(rr);
            dj.disparity = Some(dd);
        }
        if dj.depth.is_some() || dj.disparity.is_some() {
            dense.push(dj);
        }
        frames.push(f.truth);
        progress(i + 1, sim.frames);
    }
    write_text(&dir.join("frames.csv"), &csv)?;
    write_text(&dir.join("truth.json"), &truth_json(sim, &frames, dense))?;
    Ok(())
}

fn truth_json(sim: &Simulator, frames: &[FrameTruth], dense: Vec<DenseJson>) -> String {
    let fps = sim.scenario.rig.fps;
    let frame_of = |t: f64| ((t * fps).ceil().max(0.0) as usize).min(sim.frames.saturating_sub(1));
    let rect = sim.rig.rectify();
    let typed = sim.typed_text();
    let t = Truth {
        version: 1,
        scenario: &sim.scenario,
        seed: sim.scenario.seed,
        fps,
        image_size: [sim.rig.left.width, sim.rig.left.height],
        rig: RigJson {
            left: sim.rig.left,
            right: sim.rig.right,
            right_from_left: (&sim.rig.right_from_left).into(),
            baseline_mm: sim.rig.right_from_left.t.norm(),
            rectified: RectJson {
                r1: rect.r1.0,
                r2: rect.r2.0,
                f_px: rect.f,
                cx: rect.cx,
                cy: rect.cy,
                baseline_mm: rect.baseline,
            },
        },
        keyboard: KeyboardJson {
            layout: sim.layout.name.clone(),
            cam_from_keyboard: (&sim.cam_from_kb).into(),
            printed: sim.scenario.keyboard.printed,
            travel_mm: if sim.scenario.keyboard.printed {
                0.0
            } else {
                sim.scenario.keyboard.travel_mm
            },
            key_top_z_mm: 0.0,
            desk_z_mm: if sim.scenario.keyboard.printed {
                0.0
            } else {
                sim.scenario.keyboard.cap_height_mm + sim.scenario.keyboard.case_height_mm
            },
        },
        fingers: stereotype_layout::Finger::ALL
            .iter()
            .map(ToString::to_string)
            .collect(),
        text: &typed,
        intended_text: &sim.scenario.typist.text,
        presses: sim
            .presses_in_clip()
            .into_iter()
            .map(|p| PressJson {
                code: p.code.clone(),
                label: p.label.clone(),
                finger: p.finger.to_string(),
                contact_ms: p.t_contact * 1e3,
                bottom_ms: p.t_bottom * 1e3,
                release_ms: p.t_release * 1e3,
                contact_frame: frame_of(p.t_contact),
                release_frame: frame_of(p.t_release),
            })
            .collect(),
        frames,
        dense,
    };
    serde_json::to_string(&t).unwrap_or_default()
}

/// A preview of frame `i`: left | right | left depth (turbo, near = red), side by side.
#[must_use]
pub fn preview(sim: &Simulator, i: usize) -> Image<Rgb8> {
    let (w, h) = (sim.rig.left.width, sim.rig.left.height);
    let mut depth = Image::<f32>::new(w, h);
    let f = sim.render_with(i, &[], Some(&mut depth));
    let inv = depth.map(|z| {
        if z.is_finite() && z > 0.0 {
            1.0 / z
        } else {
            f32::NAN
        }
    });
    let dc = colorize_disparity(&inv.view(), ColorRange::default());
    let mut out = Image::<Rgb8>::new(3 * w, h);
    for y in 0..h {
        let row = out.row_mut(y);
        row[..w].copy_from_slice(f.left.row(y));
        row[w..2 * w].copy_from_slice(f.right.row(y));
        row[2 * w..].copy_from_slice(dc.row(y));
    }
    out
}

/// The file names a recording of `n` frames has (for tests and tools).
#[must_use]
pub fn frame_paths(dir: &Path, i: usize) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("left/{i:06}.png")),
        dir.join(format!("right/{i:06}.png")),
    )
}
