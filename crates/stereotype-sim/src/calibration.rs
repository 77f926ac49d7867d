//! Calibration captures: a printed chessboard at varied poses in front of a scenario's rig,
//! rendered through both distorted cameras, so that `stereotype calibrate stereo` can be run on
//! them and scored against the true rig.
//!
//! The board is a flat plane (`cols × rows` inner corners of `square_mm` squares, OpenCV's
//! object-point order: corner `(j, i)` at `(j·s, i·s, 0)` in the board frame, a white margin
//! of 0.8 squares) in front of a uniform grey background, lit uniformly. Every sample ray is the
//! undistorted direction of its distorted sub-pixel position (as in the scene renderer), so the
//! lens distortion is exact; 16 samples per pixel on a fixed lattice anti-alias the edges, and
//! the scenario's sensor adds its read and shot noise and gamma (no blur: the board is still).
//!
//! Poses (seeded): the board's centre projects into the middle half of the left image, its
//! distance makes it 50–80 % of the image width, it is tilted up to ±35° about its x and y axes
//! and rolled up to ±25°; a pose is kept when the whole board (margin included) is at least
//! 8 px inside both images and is seen at less than 70° from its normal.

use rayon::prelude::*;
use serde::Serialize;
use stereotype_core::{Image, Rgb8};

use crate::SimError;
use crate::camera::Camera;
use crate::math::{M3, Pose, V3, v3};
use crate::render::{ROWS_PER_BAND, View, noise_key, sensor};
use crate::rng::Rng;
use crate::sim::Simulator;

/// Linear radiance of the board's white squares, black squares and the background.
const WHITE: f32 = 0.72;
const BLACK: f32 = 0.035;
const BACKGROUND: f32 = 0.22;

/// What to render. Defaults: 20 views of a 9 × 6 board with 25 mm squares (OpenCV's sample
/// board), 16 samples per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationParams {
    /// Number of stereo pairs.
    pub views: usize,
    /// Inner corners along the board's x axis.
    pub cols: usize,
    /// Inner corners along the board's y axis.
    pub rows: usize,
    /// Square side (mm).
    pub square_mm: f64,
    /// Samples per pixel.
    pub spp: usize,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            views: 20,
            cols: 9,
            rows: 6,
            square_mm: 25.0,
            spp: 16,
        }
    }
}

impl CalibrationParams {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`SimError::InvalidParam`] naming the parameter.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |name: &'static str, got: String, expected: &'static str| {
            Err(SimError::InvalidParam {
                name,
                got,
                expected,
            })
        };
        if !(1..=500).contains(&self.views) {
            return bad("views", self.views.to_string(), "1..=500");
        }
        if !(2..=40).contains(&self.cols) {
            return bad("cols", self.cols.to_string(), "2..=40");
        }
        if !(2..=40).contains(&self.rows) {
            return bad("rows", self.rows.to_string(), "2..=40");
        }
        if !(self.square_mm.is_finite() && (1.0..=200.0).contains(&self.square_mm)) {
            return bad("square_mm", self.square_mm.to_string(), "1..=200 mm");
        }
        if !(1..=64).contains(&self.spp) {
            return bad("spp", self.spp.to_string(), "1..=64");
        }
        Ok(())
    }

    /// Board extent in its own frame: `[x0, x1, y0, y1]` (mm), margin included.
    fn extent(&self) -> [f64; 4] {
        let s = self.square_mm;
        let m = 0.8 * s;
        [
            -s - m,
            self.cols as f64 * s + m,
            -s - m,
            self.rows as f64 * s + m,
        ]
    }
}

/// One rendered stereo pair of the board.
pub struct CalibrationView {
    /// Left image.
    pub left: Image<Rgb8>,
    /// Right image.
    pub right: Image<Rgb8>,
    /// The board's pose in the left camera (`p_left = R · p_board + t`).
    pub left_from_board: Pose,
    /// The inner corners' distorted pixel positions in the left image (OpenCV order).
    pub left_corners: Vec<[f64; 2]>,
    /// The same in the right image.
    pub right_corners: Vec<[f64; 2]>,
}

fn project_all(cam: &Camera, pose: &Pose, pts: &[V3]) -> Option<Vec<[f64; 2]>> {
    pts.iter()
        .map(|&p| cam.project(pose.apply(p)).map(|(x, y)| [x, y]))
        .collect()
}

fn inside(cam: &Camera, px: &[[f64; 2]], margin: f64) -> bool {
    px.iter().all(|&[x, y]| {
        x >= margin
            && y >= margin
            && x <= cam.width as f64 - 1.0 - margin
            && y <= cam.height as f64 - 1.0 - margin
    })
}

impl Simulator {
    /// The seeded board poses (left camera frame) of a calibration capture.
    fn calibration_poses(&self, p: &CalibrationParams) -> Vec<Pose> {
        let (l, r) = (&self.rig.left, &self.rig.right);
        let rfl = self.rig.right_from_left;
        let [x0, x1, y0, y1] = p.extent();
        // The outline, sampled densely enough that distortion cannot bend an edge outside.
        let mut outline = Vec::new();
        for k in 0..=16 {
            let a = k as f64 / 16.0;
            outline.push(v3(x0 + a * (x1 - x0), y0, 0.0));
            outline.push(v3(x0 + a * (x1 - x0), y1, 0.0));
            outline.push(v3(x0, y0 + a * (y1 - y0), 0.0));
            outline.push(v3(x1, y0 + a * (y1 - y0), 0.0));
        }
        let centre = v3(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
        let mut rng = Rng::new(self.scenario.seed ^ 0xCA11_B0A2D);
        let mut poses = Vec::with_capacity(p.views);
        let mut tries = 0;
        while poses.len() < p.views && tries < 200 * p.views {
            tries += 1;
            let frac = rng.range(0.5, 0.8);
            let z = l.fx * (x1 - x0) / (frac * l.width as f64);
            let u = rng.range(0.25, 0.75) * l.width as f64;
            let vv = rng.range(0.25, 0.75) * l.height as f64;
            let Some((nx, ny)) = l.unproject(u, vv) else {
                continue;
            };
            let c = v3(nx * z, ny * z, z);
            let rot = M3::rotation(v3(0.0, 0.0, 1.0), rng.range(-25.0, 25.0).to_radians())
                * M3::rotation(v3(0.0, 1.0, 0.0), rng.range(-35.0, 35.0).to_radians())
                * M3::rotation(v3(1.0, 0.0, 0.0), rng.range(-35.0, 35.0).to_radians());
            let pose = Pose {
                r: rot,
                t: c - rot * centre,
            };
            // Seen at less than 70° from the normal from both cameras.
            let n = rot * v3(0.0, 0.0, 1.0);
            let right_centre = rfl.inverse().t;
            let facing = |eye: V3| (c - eye).normalized().dot(n).abs() > 20f64.to_radians().sin();
            if !facing(V3::default()) || !facing(right_centre) {
                continue;
            }
            let right_pose = rfl.compose(&pose);
            let ok = project_all(l, &pose, &outline).is_some_and(|q| inside(l, &q, 8.0))
                && project_all(r, &right_pose, &outline).is_some_and(|q| inside(r, &q, 8.0));
            if ok {
                poses.push(pose);
            }
        }
        poses
    }

    /// Renders a calibration capture through this simulator's rig (see the module doc); fewer
    /// than `p.views` pairs only when no valid pose is found for the board (a board too big for
    /// the image), calling `progress(done, total)` after each pair.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn render_calibration(
        &self,
        p: &CalibrationParams,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<CalibrationView>, SimError> {
        p.validate()?;
        let poses = self.calibration_poses(p);
        let (l, r) = (&self.rig.left, &self.rig.right);
        // The scenario's own ray tables (keyboard frame) when the sample count matches, else
        // tables in each camera's frame.
        let own;
        let (lv, rv, left_from_view, right_from_view) = if p.spp == self.scenario.sensor.spp {
            (
                &self.left_view,
                &self.right_view,
                self.cam_from_kb,
                self.rig.right_from_left.compose(&self.cam_from_kb),
            )
        } else {
            own = (
                View::distorted(l, M3::IDENTITY, V3::default(), p.spp),
                View::distorted(r, M3::IDENTITY, V3::default(), p.spp),
            );
            (&own.0, &own.1, Pose::IDENTITY, Pose::IDENTITY)
        };
        let corners: Vec<V3> = (0..p.rows)
            .flat_map(|i| {
                (0..p.cols).map(move |j| v3(j as f64 * p.square_mm, i as f64 * p.square_mm, 0.0))
            })
            .collect();
        let mut out = Vec::with_capacity(poses.len());
        for (k, pose) in poses.iter().enumerate() {
            let right_pose = self.rig.right_from_left.compose(pose);
            let lb = left_from_view.inverse().compose(pose);
            let rb = right_from_view.inverse().compose(&right_pose);
            let left = self.render_board(lv, &lb, p, k as u64, 0);
            let right = self.render_board(rv, &rb, p, k as u64, 1);
            let lc = project_all(l, pose, &corners).unwrap_or_default();
            let rc = project_all(r, &right_pose, &corners).unwrap_or_default();
            out.push(CalibrationView {
                left,
                right,
                left_from_board: *pose,
                left_corners: lc,
                right_corners: rc,
            });
            progress(k + 1, poses.len());
        }
        Ok(out)
    }

    /// One view of the board at `view_from_board` (in the frame of `view`'s rays).
    fn render_board(
        &self,
        view: &View,
        view_from_board: &Pose,
        p: &CalibrationParams,
        index: u64,
        cam_id: u64,
    ) -> Image<Rgb8> {
        let sh = &self.shading;
        let (w, spp) = (view.width, view.spp);
        let board_from_view = view_from_board.inverse();
        let n = view_from_board.r * v3(0.0, 0.0, 1.0);
        let o = view.origin;
        let c = view_from_board.t - o;
        let [x0, x1, y0, y1] = p.extent();
        let s = p.square_mm;
        // Calibration views are numbered apart from the clip's frames for the noise.
        let key0 = noise_key(sh, index.wrapping_add(1 << 40), cam_id);
        let mut img = Image::<Rgb8>::new(view.width, view.height);
        img.par_row_bands_mut(ROWS_PER_BAND)
            .for_each(|(y0b, mut band)| {
                for by in 0..band.height() {
                    let y = y0b + by;
                    for (x, px) in band.row_mut(by).iter_mut().enumerate() {
                        let pix = y * w + x;
                        let mut acc = 0.0f32;
                        for smp in 0..spp {
                            let [dx, dy, dz] = view.dirs[pix * spp + smp];
                            let d = v3(f64::from(dx), f64::from(dy), f64::from(dz));
                            let den = n.dot(d);
                            let mut v = BACKGROUND;
                            if den.abs() > 1e-12 {
                                let t = n.dot(c) / den;
                                if t > 0.0 {
                                    let q = board_from_view.apply(o + d * t);
                                    if q.x >= x0 && q.x < x1 && q.y >= y0 && q.y < y1 {
                                        let (a, b) = ((q.x / s).floor(), (q.y / s).floor());
                                        let on_squares = a >= -1.0
                                            && a <= p.cols as f64 - 1.0
                                            && b >= -1.0
                                            && b <= p.rows as f64 - 1.0;
                                        let dark = ((a + b) as i64).rem_euclid(2) == 0;
                                        v = if on_squares && dark { BLACK } else { WHITE };
                                    }
                                }
                            }
                            acc += v;
                        }
                        let pkey = key0 ^ (pix as u64).wrapping_mul(0x9E37_79B9);
                        *px = sensor(sh, [acc; 3], spp, 1.0, pkey);
                    }
                }
            });
        img
    }
}

#[derive(Serialize)]
struct BoardJson {
    cols: usize,
    rows: usize,
    square_mm: f64,
}

#[derive(Serialize)]
struct ViewJson {
    left: String,
    right: String,
    #[serde(rename = "left_from_board")]
    pose: PoseJson,
    left_corners: Vec<[f64; 2]>,
    right_corners: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct PoseJson {
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t_mm: [f64; 3],
}

#[derive(Serialize)]
struct CaptureJson<'a> {
    version: u32,
    scenario: &'a str,
    seed: u64,
    board: BoardJson,
    rig: &'a crate::camera::Rig,
    baseline_mm: f64,
    views: Vec<ViewJson>,
}

/// Renders a calibration capture and writes it into `dir` (which must exist):
/// `left/NNNNNN.png`, `right/NNNNNN.png`, `rig_true.yaml` (the true rig, the recording's
/// `rig.yaml` format) and `truth.json` (board, true rig, every pose and the true corner pixels);
/// returns the number of pairs written.
///
/// # Errors
/// Invalid parameters or a file that cannot be written.
pub fn write_calibration(
    sim: &Simulator,
    dir: &std::path::Path,
    p: &CalibrationParams,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<usize, SimError> {
    let views = sim.render_calibration(p, progress)?;
    for sub in ["left", "right"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|source| SimError::Io { path: d, source })?;
    }
    let mut vj = Vec::with_capacity(views.len());
    for (k, v) in views.iter().enumerate() {
        let (ln, rn) = (format!("left/{k:06}.png"), format!("right/{k:06}.png"));
        stereotype_core::io::save(dir.join(&ln), &v.left.view())?;
        stereotype_core::io::save(dir.join(&rn), &v.right.view())?;
        vj.push(ViewJson {
            left: ln,
            right: rn,
            pose: PoseJson {
                r: v.left_from_board.r.0,
                t_mm: v.left_from_board.t.to_array(),
            },
            left_corners: v.left_corners.clone(),
            right_corners: v.right_corners.clone(),
        });
    }
    let text = serde_json::to_string_pretty(&CaptureJson {
        version: 1,
        scenario: &sim.scenario.name,
        seed: sim.scenario.seed,
        board: BoardJson {
            cols: p.cols,
            rows: p.rows,
            square_mm: p.square_mm,
        },
        rig: &sim.rig,
        baseline_mm: sim.rig.right_from_left.t.norm(),
        views: vj,
    })
    .unwrap_or_default();
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| SimError::Io { path, source })
    };
    write("truth.json", &text)?;
    write("rig_true.yaml", &crate::recording::rig_yaml(&sim.rig))?;
    Ok(views.len())
}
