//! The simulator: a scenario becomes a rig, a keyboard, a typing plan and a scene; each frame
//! is rendered in both views together with its ground truth.

use serde::Serialize;
use stereotype_core::{Image, Rgb8};
use stereotype_layout::{Finger, Layout};

use crate::SimError;
use crate::cache::{StaticCache, render_view_cached};
use crate::camera::{Camera, Rectification, Rig};
use crate::math::{M3, Pose, V3, v3};
use crate::render::{FrameScene, Shading, View, render_depth, render_view, visible};
use crate::scenario::{CameraSpec, Scenario};
use crate::scene::{DynScene, StaticScene};
use crate::typist::Plan;

/// Contact state of a fingertip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Contact {
    /// In the air.
    None,
    /// The pad rests on a key top that is not moving (a hard negative).
    Touch,
    /// The pad is on a key that is going down, held or coming up.
    Press,
    /// The pad is on the desk (or the paper outside the printed keys).
    Desk,
}

/// Ground truth of one fingertip in one frame.
#[derive(Clone, Debug, Serialize)]
pub struct TipTruth {
    /// `L1` … `R5`.
    pub finger: Finger,
    /// Centre of the distal phalanx's end sphere, keyboard frame (mm).
    pub kb_mm: [f64; 3],
    /// The same point in the left camera frame (mm).
    pub cam_mm: [f64; 3],
    /// Height of the pad (the lowest point of the tip sphere) above the key-top plane (mm).
    pub height_mm: f64,
    /// Distorted pixel position in the left image (null behind the camera).
    pub left_px: Option<[f64; 2]>,
    /// Distorted pixel position in the right image.
    pub right_px: Option<[f64; 2]>,
    /// In the left image and not hidden by anything.
    pub visible_left: bool,
    /// In the right image and not hidden by anything.
    pub visible_right: bool,
    /// Contact state.
    pub contact: Contact,
    /// Code of the key under the tip, if any.
    pub key: Option<String>,
}

/// Ground truth of one frame.
#[derive(Clone, Debug, Serialize)]
pub struct FrameTruth {
    /// Frame index.
    pub index: usize,
    /// Timestamp (ns from the start).
    pub t_ns: u64,
    /// All ten fingertips, `L1 … L5, R1 … R5`.
    pub fingertips: Vec<TipTruth>,
}

/// A rendered stereo frame.
pub struct Frame {
    /// Left image.
    pub left: Image<Rgb8>,
    /// Right image.
    pub right: Image<Rgb8>,
    /// Ground truth.
    pub truth: FrameTruth,
}

/// A rectified pair with exact disparity.
pub struct RectifiedFrame {
    /// Rectified left image (no noise, no blur).
    pub left: Image<Rgb8>,
    /// Rectified right image.
    pub right: Image<Rgb8>,
    /// Disparity of the rectified left image, `f·B/Z` (px, NaN where nothing is hit).
    pub disparity: Image<f32>,
    /// Disparity of the rectified right image (px): right pixel `x` sees the point that left
    /// pixel `x + d` sees unless it is occluded there (for left–right checks).
    pub disparity_right: Image<f32>,
}

/// Everything needed to render a scenario.
pub struct Simulator {
    /// The scenario.
    pub scenario: Scenario,
    /// The keyboard layout.
    pub layout: Layout,
    /// The true rig.
    pub rig: Rig,
    /// Left camera from keyboard.
    pub cam_from_kb: Pose,
    /// The typing plan.
    pub plan: Plan,
    /// Number of frames.
    pub frames: usize,
    world: StaticScene,
    pub(crate) shading: Shading,
    pub(crate) left_view: View,
    pub(crate) right_view: View,
    right_from_kb: Pose,
    /// Static-scene caches of both views (`None`: every ray is traced in full).
    caches: Option<Box<(StaticCache, StaticCache)>>,
}

fn camera(spec: &CameraSpec, w: usize, h: usize, right: bool) -> Camera {
    let fx0 = 0.8 * w as f64 * if right { 1.006 } else { 1.0 };
    let fx = spec.fx.unwrap_or(fx0);
    let (dcx, dcy) = if right { (2.5, -1.8) } else { (0.0, 0.0) };
    Camera {
        width: w,
        height: h,
        fx,
        fy: spec.fy.unwrap_or(fx * if right { 0.998 } else { 1.0 }),
        cx: spec.cx.unwrap_or((w as f64 - 1.0) * 0.5 + dcx),
        cy: spec.cy.unwrap_or((h as f64 - 1.0) * 0.5 + dcy),
        dist: spec.dist.unwrap_or(if right {
            [-0.095, 0.035, -0.0006, 0.0004, 0.0]
        } else {
            [-0.10, 0.04, 0.0008, -0.0005, 0.0]
        }),
    }
}

impl Simulator {
    /// Builds the simulator: layout, rig, plan and scene; `seed` overrides the scenario's.
    ///
    /// # Errors
    /// An invalid scenario, a layout that cannot be loaded, or text it cannot type.
    pub fn new(scenario: &Scenario, seed: Option<u64>) -> Result<Simulator, SimError> {
        let mut sc = scenario.clone();
        if let Some(s) = seed {
            sc.seed = s;
        }
        sc.validate()?;
        let layout = Layout::resolve(&sc.keyboard.layout)?;
        let r = &sc.rig;
        let (w, h) = (r.width, r.height);
        let left = camera(&r.left, w, h, false);
        let right = camera(&r.right, w, h, true);
        // The rig looks at the keyboard centre from above its far side.
        let b = layout.bounds();
        let centre = v3(b.u + 0.5 * b.w, b.v + 0.5 * b.h, 0.0);
        let (tilt, yaw, roll) = (
            r.tilt_deg.to_radians(),
            r.yaw_deg.to_radians(),
            r.roll_deg.to_radians(),
        );
        let rz = M3::rotation(v3(0.0, 0.0, 1.0), yaw);
        let z_cam = rz * v3(0.0, tilt.sin(), tilt.cos());
        let x0 = rz * v3(1.0, 0.0, 0.0);
        let y0 = z_cam.cross(x0);
        let (x_cam, y_cam) = (
            x0 * roll.cos() + y0 * roll.sin(),
            y0 * roll.cos() - x0 * roll.sin(),
        );
        let mid = centre - z_cam * r.distance_mm;
        let eye = mid - x_cam * (0.5 * r.baseline_mm);
        // kb_from_cam has the camera axes as columns.
        let kb_from_cam_r = M3::from_rows(x_cam, y_cam, z_cam).transpose();
        let kb_from_cam = Pose {
            r: kb_from_cam_r,
            t: eye,
        };
        let cam_from_kb = kb_from_cam.inverse();
        let md = r.misalign_deg.map(f64::to_radians);
        let r_mis = M3::rotation(v3(1.0, 0.0, 0.0), md[0])
            * M3::rotation(v3(0.0, 1.0, 0.0), md[1])
            * M3::rotation(v3(0.0, 0.0, 1.0), md[2]);
        let c_right = v3(
            r.baseline_mm + r.misalign_mm[0],
            r.misalign_mm[1],
            r.misalign_mm[2],
        );
        let right_from_left = Pose {
            r: r_mis,
            t: -(r_mis * c_right),
        };
        let rig = Rig {
            left,
            right,
            right_from_left,
        };
        let right_from_kb = right_from_left.compose(&cam_from_kb);
        let plan = Plan::new(&sc, &layout, sc.seed)?;
        let seconds = if sc.seconds > 0.0 {
            sc.seconds
        } else {
            plan.duration
        };
        let frames = ((seconds * r.fps).round() as usize).max(1);
        let world = StaticScene::new(&sc, &layout);
        let shading = Shading::new(&sc, seconds);
        let spp = sc.sensor.spp;
        let left_view = View::distorted(&left, kb_from_cam.r, kb_from_cam.t, spp);
        let kb_from_right = right_from_kb.inverse();
        let right_view = View::distorted(&right, kb_from_right.r, kb_from_right.t, spp);
        let caches = Some(Box::new((
            StaticCache::new(&left_view, &world, &shading),
            StaticCache::new(&right_view, &world, &shading),
        )));
        Ok(Simulator {
            scenario: sc,
            layout,
            rig,
            cam_from_kb,
            plan,
            frames,
            world,
            shading,
            left_view,
            right_view,
            right_from_kb,
            caches,
        })
    }

    /// The same simulator without the static-scene cache: every sample ray is traced in full
    /// (the reference the cached renderer is tested against; same output, slower).
    #[must_use]
    pub fn without_cache(mut self) -> Simulator {
        self.caches = None;
        self
    }

    /// Renders both views of the frame scene `fs` with `sh`, through the caches when present.
    fn render_pair(&self, fs: &FrameScene<'_>, sh: &Shading) -> (Image<Rgb8>, Image<Rgb8>) {
        let (w, h) = (self.rig.left.width, self.rig.left.height);
        let mut left = Image::<Rgb8>::new(w, h);
        let mut right = Image::<Rgb8>::new(w, h);
        if let Some(c) = &self.caches {
            render_view_cached(&self.left_view, &c.0, fs, sh, 0, &mut left);
            render_view_cached(&self.right_view, &c.1, fs, sh, 1, &mut right);
        } else {
            render_view(&self.left_view, fs, sh, 0, &mut left);
            render_view(&self.right_view, fs, sh, 1, &mut right);
        }
        (left, right)
    }

    /// Time of frame `i` in seconds.
    #[must_use]
    pub fn frame_time(&self, i: usize) -> f64 {
        i as f64 / self.scenario.rig.fps
    }

    /// The dynamic scene at time `t`.
    #[must_use]
    pub fn state_at(&self, t: f64) -> DynScene {
        let depth = (0..self.layout.keys().len())
            .map(|k| self.plan.key_depth(k, t))
            .collect();
        DynScene::new(depth, &self.plan.hands(t))
    }

    fn states(&self, t: f64, sh: &Shading) -> Vec<DynScene> {
        let n = sh.time_samples.max(1);
        (0..n)
            .map(|k| {
                let dt = if n > 1 {
                    ((k as f64 + 0.5) / n as f64 - 0.5) * sh.shutter_s
                } else {
                    0.0
                };
                self.state_at(t + dt)
            })
            .collect()
    }

    /// Renders frame `i` (both views) with its ground truth.
    #[must_use]
    pub fn render(&self, i: usize) -> Frame {
        self.render_with(i, &[], None)
    }

    /// Renders frame `i` with extra marker spheres `(centre kb mm, radius)`, optionally clean
    /// (no noise, blur or JPEG), and the left depth map when `depth` is given.
    #[must_use]
    pub fn render_with(
        &self,
        i: usize,
        markers: &[(V3, f64)],
        depth: Option<&mut Image<f32>>,
    ) -> Frame {
        self.render_opts(i, markers, depth, false)
    }

    /// As [`Simulator::render_with`]; `clean` turns noise, blur, drift and JPEG off.
    #[must_use]
    pub fn render_opts(
        &self,
        i: usize,
        markers: &[(V3, f64)],
        depth: Option<&mut Image<f32>>,
        clean: bool,
    ) -> Frame {
        let t = self.frame_time(i);
        let sh = if clean {
            self.shading.clean()
        } else {
            self.shading.clone()
        };
        let mut states = self.states(t, &sh);
        for s in &mut states {
            s.markers = markers.to_vec();
        }
        let fs = FrameScene {
            world: &self.world,
            states: &states,
            t,
            index: i as u64,
        };
        let (left, right) = self.render_pair(&fs, &sh);
        if let Some(d) = depth {
            let mut st = self.state_at(t);
            st.markers = markers.to_vec();
            render_depth(&self.left_view, &self.world, &st, d);
        }
        Frame {
            left,
            right,
            truth: self.truth(i),
        }
    }

    /// Renders both views of an arbitrary scene state at the time of frame `i`, without noise,
    /// blur or JPEG (for tests: markers alone, keys held down by hand).
    #[must_use]
    pub fn render_state(&self, i: usize, state: &DynScene) -> (Image<Rgb8>, Image<Rgb8>) {
        let sh = self.shading.clean();
        let states = std::slice::from_ref(state);
        let fs = FrameScene {
            world: &self.world,
            states,
            t: self.frame_time(i),
            index: i as u64,
        };
        self.render_pair(&fs, &sh)
    }

    /// The left depth map of a scene state (mm along the optical axis, NaN where empty).
    pub fn depth_of_state(&self, state: &DynScene, out: &mut Image<f32>) {
        render_depth(&self.left_view, &self.world, state, out);
    }

    /// The ground truth of frame `i` without rendering.
    #[must_use]
    pub fn truth(&self, i: usize) -> FrameTruth {
        let t = self.frame_time(i);
        let hands = self.plan.hands(t);
        let st = DynScene::new(
            (0..self.layout.keys().len())
                .map(|k| self.plan.key_depth(k, t))
                .collect(),
            &hands,
        );
        let mut tips = Vec::with_capacity(10);
        for f in Finger::ALL {
            let hp = &hands[usize::from(f.hand == stereotype_layout::Hand::Right)];
            let d = usize::from(f.digit - 1);
            let p = hp.joints[d][3];
            let r = hp.tip_radius[d];
            let pc = self.cam_from_kb.apply(p);
            let pr = self.right_from_kb.apply(p);
            let inside = |q: Option<(f64, f64)>, c: &Camera| {
                q.is_some_and(|(x, y)| {
                    x >= -0.5 && y >= -0.5 && x < c.width as f64 - 0.5 && y < c.height as f64 - 0.5
                })
            };
            let lq = self.rig.left.project(pc);
            let rq = self.rig.right.project(pr);
            let vis_l = inside(lq, &self.rig.left)
                && visible(
                    &self.world,
                    &st,
                    self.left_view.origin,
                    p,
                    hp.joints[d][2],
                    r,
                );
            let vis_r = inside(rq, &self.rig.right)
                && visible(
                    &self.world,
                    &st,
                    self.right_view.origin,
                    p,
                    hp.joints[d][2],
                    r,
                );
            let pad = p.z + r;
            let key = self.layout.keys().iter().position(|k| k.contains(p.x, p.y));
            let contact = match key {
                Some(ki) if !self.scenario.keyboard.printed => {
                    let top = self.plan.key_depth(ki, t);
                    if pad < top - 0.3 || top - pad > 0.5 {
                        Contact::None
                    } else if top > 1e-3 {
                        Contact::Press
                    } else {
                        Contact::Touch
                    }
                }
                Some(_) => {
                    if pad >= -0.5 {
                        if self
                            .plan
                            .presses
                            .iter()
                            .any(|pr| pr.finger == f && t >= pr.t_contact && t <= pr.t_release)
                        {
                            Contact::Press
                        } else {
                            Contact::Touch
                        }
                    } else {
                        Contact::None
                    }
                }
                None => {
                    let on_case = !self.scenario.keyboard.printed && {
                        let [u0, u1, v0, v1] = self.world.case;
                        p.x > u0 && p.x < u1 && p.y > v0 && p.y < v1
                    };
                    let surface = if on_case {
                        self.world.case_top
                    } else {
                        self.world.desk_z
                    };
                    if pad >= surface - 0.5 {
                        Contact::Desk
                    } else {
                        Contact::None
                    }
                }
            };
            tips.push(TipTruth {
                finger: f,
                kb_mm: p.to_array(),
                cam_mm: pc.to_array(),
                height_mm: -pad,
                left_px: lq.map(|(x, y)| [x, y]),
                right_px: rq.map(|(x, y)| [x, y]),
                visible_left: vis_l,
                visible_right: vis_r,
                contact,
                key: key.map(|k| self.layout.keys()[k].code.clone()),
            });
        }
        FrameTruth {
            index: i,
            t_ns: (t * 1e9).round() as u64,
            fingertips: tips,
        }
    }

    /// The presses the clip shows: those whose key has gone down to its actuation point
    /// ([`crate::typist::Press::t_actuation`]; on paper: whose pad touches it) at or before
    /// the last frame. A press that has only begun when the clip ends, its pad on the key top
    /// in the last frame, is not in it: no frame shows the key going down, so nothing tells it
    /// from a finger coming to rest there, and a keyboard would not have registered it yet.
    #[must_use]
    pub fn presses_in_clip(&self) -> Vec<&crate::typist::Press> {
        // A microsecond's slack: an actuation that falls on the last frame's instant counts.
        let last = (self.frames.max(1) - 1) as f64 / self.scenario.rig.fps + 1e-6;
        self.plan
            .presses
            .iter()
            .filter(|p| p.t_actuation() <= last)
            .collect()
    }

    /// The text typed by the presses inside the clip (Shift applied, Backspace deleting).
    #[must_use]
    pub fn typed_text(&self) -> String {
        let presses = self.presses_in_clip();
        let mut out = String::new();
        for p in &presses {
            match p.code.as_str() {
                "Backspace" => {
                    out.pop();
                }
                c if c.starts_with("Shift") => {}
                _ => {
                    let shift = presses.iter().any(|s| {
                        s.code.starts_with("Shift")
                            && s.t_contact <= p.t_contact
                            && s.t_release >= p.t_contact
                    });
                    if let Some(ch) = self.layout.keys()[p.key_index].text(shift) {
                        out.push(ch);
                    }
                }
            }
        }
        out
    }

    /// The rectification of the true rig.
    #[must_use]
    pub fn rectification(&self) -> Rectification {
        self.rig.rectify()
    }

    /// Renders frame `i` through the rectified cameras (no distortion, no noise or blur) with
    /// the exact disparity `f·B/Z` of every left pixel centre; `spp` samples per pixel.
    #[must_use]
    pub fn render_rectified(&self, i: usize, spp: usize) -> RectifiedFrame {
        let rect = self.rig.rectify();
        let (w, h) = (self.rig.left.width, self.rig.left.height);
        let kb_from_left = self.cam_from_kb.inverse();
        // Rectified-left → keyboard: kb_from_left · R1ᵀ; the rectified right camera sits at
        // (B, 0, 0) in rectified-left coordinates.
        let kb_from_rl = kb_from_left.r * rect.r1.transpose();
        let origin_r = kb_from_left.apply(rect.r1.transpose() * v3(rect.baseline, 0.0, 0.0));
        let lv = View::pinhole(
            w,
            h,
            rect.f,
            rect.cx,
            rect.cy,
            kb_from_rl,
            kb_from_left.t,
            spp.max(1),
        );
        let rv = View::pinhole(
            w,
            h,
            rect.f,
            rect.cx,
            rect.cy,
            kb_from_rl,
            origin_r,
            spp.max(1),
        );
        let t = self.frame_time(i);
        let sh = self.shading.clean();
        let states = vec![self.state_at(t)];
        let fs = FrameScene {
            world: &self.world,
            states: &states,
            t,
            index: i as u64,
        };
        let mut left = Image::<Rgb8>::new(w, h);
        let mut right = Image::<Rgb8>::new(w, h);
        let mut depth = Image::<f32>::new(w, h);
        render_view(&lv, &fs, &sh, 0, &mut left);
        render_view(&rv, &fs, &sh, 1, &mut right);
        render_depth(&lv, &self.world, &states[0], &mut depth);
        let mut depth_r = Image::<f32>::new(w, h);
        render_depth(&rv, &self.world, &states[0], &mut depth_r);
        let fb = (rect.f * rect.baseline) as f32;
        let to_d = |z: f32| {
            if z.is_finite() && z > 0.0 {
                fb / z
            } else {
                f32::NAN
            }
        };
        RectifiedFrame {
            left,
            right,
            disparity: depth.map(to_d),
            disparity_right: depth_r.map(to_d),
        }
    }
}
