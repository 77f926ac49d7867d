//! Scenario files: TOML, every field optional over the documented default, unknown fields an
//! error. `Scenario::default()` is the `quickstart` scene; see `docs/algorithms/sim.md` for the
//! built-ins.
//!
//! ```toml
//! name = "my-scene"
//! seconds = 3.0
//! [rig]
//! width = 640
//! height = 480
//! distance_mm = 450
//! [typist]
//! text = "hello world"
//! wpm = 60
//! ```

use serde::{Deserialize, Serialize};

use crate::SimError;

/// A whole scene: rig, keyboard, desk, lighting, sensor and typist.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A name for the recording (free text).
    pub name: String,
    /// Length of the clip in seconds (default 4; 0 = as long as the text takes).
    pub seconds: f64,
    /// Seed of every random choice (timing jitter, noise, typos).
    pub seed: u64,
    /// Cameras and their pose.
    pub rig: RigSpec,
    /// The keyboard.
    pub keyboard: KeyboardSpec,
    /// The desk under it.
    pub desk: DeskSpec,
    /// Light.
    pub lighting: LightingSpec,
    /// Image formation.
    pub sensor: SensorSpec,
    /// Who types what.
    pub typist: TypistSpec,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "quickstart".into(),
            seconds: 4.0,
            seed: 1,
            rig: RigSpec::default(),
            keyboard: KeyboardSpec::default(),
            desk: DeskSpec::default(),
            lighting: LightingSpec::default(),
            sensor: SensorSpec::default(),
            typist: TypistSpec::default(),
        }
    }
}

/// One camera's intrinsics; unset values derive from the image size.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSpec {
    /// Focal length x in pixels (default 0.8 × width, about 64° horizontal field of view).
    pub fx: Option<f64>,
    /// Focal length y (default fx).
    pub fy: Option<f64>,
    /// Principal point x (default (width − 1)/2).
    pub cx: Option<f64>,
    /// Principal point y (default (height − 1)/2).
    pub cy: Option<f64>,
    /// Brown–Conrady `[k1, k2, p1, p2, k3]` (default a mild webcam barrel).
    pub dist: Option<[f64; 5]>,
}

/// The stereo rig and where it looks from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigSpec {
    /// Image width (default 640).
    pub width: usize,
    /// Image height (default 480).
    pub height: usize,
    /// Frames per second (default 60).
    pub fps: f64,
    /// Left camera intrinsics.
    pub left: CameraSpec,
    /// Right camera intrinsics (defaults differ slightly from the left's, as real pairs do).
    pub right: CameraSpec,
    /// Distance between the optical centres in mm (default 60).
    pub baseline_mm: f64,
    /// Right camera's extra rotation in degrees about its x, y, z axes (default
    /// `[0.4, -0.3, 0.25]`, so rectification is not the identity).
    pub misalign_deg: [f64; 3],
    /// Right camera's extra offset in mm added to the baseline (default `[0, 0.6, -0.4]`).
    pub misalign_mm: [f64; 3],
    /// Distance from the left camera to the keyboard's centre in mm (300–700, default 450).
    pub distance_mm: f64,
    /// Angle of the view from straight down in degrees (0 = looking straight down; the camera
    /// leans out over the far side of the keyboard; default 35).
    pub tilt_deg: f64,
    /// Rotation of the rig about the vertical through the keyboard centre (default 0).
    pub yaw_deg: f64,
    /// Rotation of the rig about its viewing direction (default 0).
    pub roll_deg: f64,
}

impl Default for RigSpec {
    fn default() -> Self {
        RigSpec {
            width: 640,
            height: 480,
            fps: 60.0,
            left: CameraSpec::default(),
            right: CameraSpec::default(),
            baseline_mm: 60.0,
            misalign_deg: [0.4, -0.3, 0.25],
            misalign_mm: [0.0, 0.6, -0.4],
            distance_mm: 450.0,
            tilt_deg: 35.0,
            yaw_deg: 0.0,
            roll_deg: 0.0,
        }
    }
}

/// The keyboard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyboardSpec {
    /// A built-in layout name or a KLE / QMK / layout.json file (default `ansi-tkl`).
    pub layout: String,
    /// A flat keyboard printed on paper: no caps, no travel (default false).
    pub printed: bool,
    /// Key travel in mm (default 4).
    pub travel_mm: f64,
    /// Height of the key tops above the keyboard case top in mm (default 7).
    pub cap_height_mm: f64,
    /// Height of the case top above the desk in mm (default 10).
    pub case_height_mm: f64,
    /// Gap between neighbouring caps in mm (default 1.6).
    pub cap_gap_mm: f64,
    /// Key cap colour, sRGB 0–255 (default dark grey).
    pub cap_color: [u8; 3],
    /// Legend colour (default near white).
    pub legend_color: [u8; 3],
    /// Case colour (default black).
    pub case_color: [u8; 3],
    /// Draw legends (default true).
    pub legends: bool,
    /// Specular strength of the caps, 0–1 (default 0.25).
    pub gloss: f64,
}

impl Default for KeyboardSpec {
    fn default() -> Self {
        KeyboardSpec {
            layout: "ansi-tkl".into(),
            printed: false,
            travel_mm: 4.0,
            cap_height_mm: 7.0,
            case_height_mm: 10.0,
            cap_gap_mm: 1.6,
            cap_color: [58, 60, 66],
            legend_color: [235, 235, 230],
            case_color: [28, 28, 32],
            legends: true,
            gloss: 0.25,
        }
    }
}

/// The desk: a plane with a procedural wood-like texture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeskSpec {
    /// Base colour (default light oak).
    pub color: [u8; 3],
    /// Texture contrast 0–1 (default 0.35).
    pub texture: f64,
    /// Texture feature size in mm (default 6).
    pub texture_scale_mm: f64,
}

impl Default for DeskSpec {
    fn default() -> Self {
        DeskSpec {
            color: [176, 140, 100],
            texture: 0.35,
            texture_scale_mm: 6.0,
        }
    }
}

/// Directional + ambient light.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingSpec {
    /// Elevation of the directional light above the desk in degrees (default 60).
    pub elevation_deg: f64,
    /// Azimuth in degrees, 0 = from the far side of the keyboard, 90 = from the right (default 30).
    pub azimuth_deg: f64,
    /// Directional intensity (default 0.85).
    pub intensity: f64,
    /// Ambient intensity (default 0.3).
    pub ambient: f64,
    /// Angular radius of the light in degrees, for soft shadows (default 4).
    pub softness_deg: f64,
    /// Relative amplitude of a slow intensity drift over the clip (default 0.05).
    pub drift: f64,
    /// Exposure multiplier (default 1).
    pub exposure: f64,
}

impl Default for LightingSpec {
    fn default() -> Self {
        LightingSpec {
            elevation_deg: 60.0,
            azimuth_deg: 30.0,
            intensity: 0.85,
            ambient: 0.3,
            softness_deg: 4.0,
            drift: 0.05,
            exposure: 1.0,
        }
    }
}

/// Image formation on the sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSpec {
    /// Samples per pixel (1–64, default 4; a 2×2 grid for 4, rotated grids above).
    pub spp: usize,
    /// Read noise, standard deviation in 8-bit levels (default 1).
    pub read_noise: f64,
    /// Shot noise: standard deviation in levels at full white; scales with √signal (default 2).
    pub shot_noise: f64,
    /// Display gamma applied to linear light (default 2.2).
    pub gamma: f64,
    /// Fraction of the frame time the shutter is open, for motion blur (0–1, default 0.5).
    pub shutter: f64,
    /// Distinct instants sampled within the shutter time (1 = no blur; default 2).
    pub time_samples: usize,
    /// JPEG quality 1–100 applied as a lossy round trip, 0 = off (default 0).
    pub jpeg_quality: u8,
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            spp: 4,
            read_noise: 1.0,
            shot_noise: 2.0,
            gamma: 2.2,
            shutter: 0.5,
            time_samples: 2,
            jpeg_quality: 0,
        }
    }
}

/// The typist.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TypistSpec {
    /// Text to type (default a pangram).
    pub text: String,
    /// Words per minute, 5 characters a word (default 45).
    pub wpm: f64,
    /// Relative standard deviation of the interval between keys (default 0.25).
    pub jitter: f64,
    /// Hand size factor (1 = an average adult hand, default 1).
    pub hand_scale: f64,
    /// Skin colour sRGB (default a medium tone).
    pub skin_color: [u8; 3],
    /// Probability per character of a typo corrected with Backspace (default 0.02).
    pub backspace_rate: f64,
    /// Thumb for the space bar: "right", "left" or "alternate" (default "right").
    pub space_thumb: String,
    /// Seconds before the first key (default 0.4).
    pub start_delay_s: f64,
    /// Idle fingers rest on the home row keys (touching, not pressing: the hard negatives)
    /// instead of hovering (default false).
    pub resting: bool,
    /// Hover height of idle fingertips above the keys, mm (default 12).
    pub hover_mm: f64,
    /// Probability per character of a hover move: a finger dips toward a key without pressing
    /// (default 0.03).
    pub hover_rate: f64,
    /// Probability per character of a finger tapping the desk off the keyboard (default 0.0).
    pub desk_tap_rate: f64,
    /// Probability per word of a pause with both hands leaving the view and coming back
    /// (default 0.0).
    pub leave_rate: f64,
    /// Key hold time range in seconds (default [0.06, 0.15]).
    pub hold_s: [f64; 2],
}

impl Default for TypistSpec {
    fn default() -> Self {
        TypistSpec {
            text: "The quick brown fox jumps over the lazy dog.".into(),
            wpm: 45.0,
            jitter: 0.25,
            hand_scale: 1.0,
            skin_color: [205, 150, 120],
            backspace_rate: 0.02,
            space_thumb: "right".into(),
            start_delay_s: 0.4,
            resting: false,
            hover_mm: 12.0,
            hover_rate: 0.03,
            desk_tap_rate: 0.0,
            leave_rate: 0.0,
            hold_s: [0.06, 0.15],
        }
    }
}

/// The built-in scenario names.
pub const BUILTIN_SCENARIOS: &[&str] = &[
    "quickstart",
    "dim-light",
    "fast-typist",
    "resting-hands",
    "printed-keyboard",
    "numpad",
    "noisy-webcam",
    "far-camera",
];

impl Scenario {
    /// A built-in scenario (see [`BUILTIN_SCENARIOS`] and `docs/algorithms/sim.md`).
    ///
    /// # Errors
    /// [`SimError::UnknownScenario`] for another name.
    pub fn builtin(name: &str) -> Result<Scenario, SimError> {
        let mut s = Scenario {
            name: name.to_string(),
            ..Scenario::default()
        };
        match name {
            // 640×480 at 60 fps, good light, a pangram.
            "quickstart" => {}
            // A quarter of the light, so the exposure is pushed and noise shows.
            "dim-light" => {
                s.lighting.intensity = 0.25;
                s.lighting.ambient = 0.08;
                s.lighting.exposure = 2.5;
                s.sensor.read_noise = 2.5;
                s.sensor.shot_noise = 4.0;
            }
            // 90 words per minute with more rhythm jitter and typos.
            "fast-typist" => {
                s.typist.wpm = 90.0;
                s.typist.jitter = 0.35;
                s.typist.backspace_rate = 0.04;
                s.typist.text = "Sphinx of black quartz, judge my vow. Pack my box with five dozen liquor jugs.".into();
            }
            // Fingers rest on the home row between words: touches that are not presses.
            "resting-hands" => {
                s.typist.resting = true;
                s.typist.wpm = 30.0;
                s.typist.hover_rate = 0.08;
                s.typist.text = "rest and type, then rest again".into();
            }
            // A flat keyboard printed on paper (no key travel) on the desk.
            "printed-keyboard" => {
                s.keyboard.printed = true;
                s.keyboard.layout = "printable".into();
                s.keyboard.cap_color = [245, 245, 240];
                s.keyboard.legend_color = [20, 20, 20];
                s.keyboard.case_color = [250, 250, 248];
            }
            // The numeric keypad, typed by the right hand.
            "numpad" => {
                s.keyboard.layout = "numpad".into();
                s.typist.text = "3.14159+2.71828-1.41421".into();
                s.typist.space_thumb = "right".into();
                s.rig.distance_mm = 330.0;
            }
            // 30 fps webcam: strong noise, long shutter (motion blur), JPEG artefacts.
            "noisy-webcam" => {
                s.rig.fps = 30.0;
                s.sensor.read_noise = 4.0;
                s.sensor.shot_noise = 6.0;
                s.sensor.shutter = 0.9;
                s.sensor.time_samples = 4;
                s.sensor.jpeg_quality = 60;
                s.rig.left.dist = Some([-0.25, 0.08, 0.002, -0.001, 0.0]);
                s.rig.right.dist = Some([-0.24, 0.07, -0.001, 0.001, 0.0]);
            }
            // 1280×720 at 650 mm: smaller hands in a bigger image.
            "far-camera" => {
                s.rig.width = 1280;
                s.rig.height = 720;
                s.rig.distance_mm = 650.0;
                s.keyboard.layout = "ansi-104".into();
            }
            _ => {
                return Err(SimError::UnknownScenario {
                    name: name.to_string(),
                    expected: BUILTIN_SCENARIOS.join(", "),
                });
            }
        }
        Ok(s)
    }

    /// Parses scenario TOML; `origin` names the file in errors.
    ///
    /// # Errors
    /// [`SimError::ScenarioParse`] (the message names the field and shows the line) or
    /// [`SimError::InvalidField`] from [`Scenario::validate`].
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, SimError> {
        let s: Scenario = toml::from_str(text).map_err(|e| SimError::ScenarioParse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// A built-in name, or a TOML file.
    ///
    /// # Errors
    /// As [`Scenario::from_toml`]; unreadable files are [`SimError::Io`]; a name that is
    /// neither is [`SimError::UnknownScenario`].
    pub fn resolve(name_or_path: &str) -> Result<Scenario, SimError> {
        if BUILTIN_SCENARIOS.contains(&name_or_path) {
            return Scenario::builtin(name_or_path);
        }
        let p = std::path::Path::new(name_or_path);
        if !p.exists() {
            return Scenario::builtin(name_or_path);
        }
        let text = std::fs::read_to_string(p).map_err(|source| SimError::Io {
            path: p.to_path_buf(),
            source,
        })?;
        Scenario::from_toml(&text, name_or_path)
    }

    /// Checks every range once.
    ///
    /// # Errors
    /// [`SimError::InvalidField`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        fn check(
            ok: bool,
            field: &'static str,
            got: impl std::fmt::Display,
            expected: &'static str,
        ) -> Result<(), SimError> {
            if ok {
                Ok(())
            } else {
                Err(SimError::InvalidField {
                    field,
                    got: got.to_string(),
                    expected,
                })
            }
        }
        let r = &self.rig;
        check(
            self.seconds.is_finite() && (0.0..=3600.0).contains(&self.seconds),
            "seconds",
            self.seconds,
            "0 to 3600",
        )?;
        check(
            (16..=8192).contains(&r.width),
            "rig.width",
            r.width,
            "16 to 8192",
        )?;
        check(
            (16..=8192).contains(&r.height),
            "rig.height",
            r.height,
            "16 to 8192",
        )?;
        check(
            r.fps.is_finite() && (1.0..=1000.0).contains(&r.fps),
            "rig.fps",
            r.fps,
            "1 to 1000",
        )?;
        check(
            r.baseline_mm.is_finite() && (5.0..=500.0).contains(&r.baseline_mm),
            "rig.baseline_mm",
            r.baseline_mm,
            "5 to 500 mm",
        )?;
        check(
            r.distance_mm.is_finite() && (100.0..=2000.0).contains(&r.distance_mm),
            "rig.distance_mm",
            r.distance_mm,
            "100 to 2000 mm (300–700 is typical)",
        )?;
        check(
            r.tilt_deg.is_finite() && (0.0..=75.0).contains(&r.tilt_deg),
            "rig.tilt_deg",
            r.tilt_deg,
            "0 to 75 degrees",
        )?;
        check(
            r.yaw_deg.is_finite() && r.yaw_deg.abs() <= 90.0,
            "rig.yaw_deg",
            r.yaw_deg,
            "-90 to 90 degrees",
        )?;
        check(
            r.roll_deg.is_finite() && r.roll_deg.abs() <= 45.0,
            "rig.roll_deg",
            r.roll_deg,
            "-45 to 45 degrees",
        )?;
        check(
            r.misalign_deg
                .iter()
                .all(|a| a.is_finite() && a.abs() <= 10.0),
            "rig.misalign_deg",
            format!("{:?}", r.misalign_deg),
            "each within ±10 degrees",
        )?;
        check(
            r.misalign_mm
                .iter()
                .all(|a| a.is_finite() && a.abs() <= 50.0),
            "rig.misalign_mm",
            format!("{:?}", r.misalign_mm),
            "each within ±50 mm",
        )?;
        for (c, fx, fy, d) in [
            ("left", "rig.left.fx", "rig.left.fy", "rig.left.dist"),
            ("right", "rig.right.fx", "rig.right.fy", "rig.right.dist"),
        ] {
            let cs = if c == "left" { &r.left } else { &r.right };
            if let Some(v) = cs.fx {
                check(v.is_finite() && v > 10.0, fx, v, "more than 10 pixels")?;
            }
            if let Some(v) = cs.fy {
                check(v.is_finite() && v > 10.0, fy, v, "more than 10 pixels")?;
            }
            if let Some(v) = cs.dist {
                check(
                    v.iter().all(|x| x.is_finite() && x.abs() < 2.0),
                    d,
                    format!("{v:?}"),
                    "five coefficients within ±2",
                )?;
            }
        }
        let k = &self.keyboard;
        check(
            k.travel_mm.is_finite() && (0.0..=10.0).contains(&k.travel_mm),
            "keyboard.travel_mm",
            k.travel_mm,
            "0 to 10 mm",
        )?;
        check(
            k.cap_height_mm.is_finite() && (0.5..=20.0).contains(&k.cap_height_mm),
            "keyboard.cap_height_mm",
            k.cap_height_mm,
            "0.5 to 20 mm",
        )?;
        check(
            k.case_height_mm.is_finite() && (0.0..=50.0).contains(&k.case_height_mm),
            "keyboard.case_height_mm",
            k.case_height_mm,
            "0 to 50 mm",
        )?;
        check(
            k.cap_gap_mm.is_finite() && (0.0..=8.0).contains(&k.cap_gap_mm),
            "keyboard.cap_gap_mm",
            k.cap_gap_mm,
            "0 to 8 mm",
        )?;
        check(
            k.gloss.is_finite() && (0.0..=1.0).contains(&k.gloss),
            "keyboard.gloss",
            k.gloss,
            "0 to 1",
        )?;
        let d = &self.desk;
        check(
            d.texture.is_finite() && (0.0..=1.0).contains(&d.texture),
            "desk.texture",
            d.texture,
            "0 to 1",
        )?;
        check(
            d.texture_scale_mm.is_finite() && (0.5..=500.0).contains(&d.texture_scale_mm),
            "desk.texture_scale_mm",
            d.texture_scale_mm,
            "0.5 to 500 mm",
        )?;
        let l = &self.lighting;
        check(
            l.elevation_deg.is_finite() && (5.0..=90.0).contains(&l.elevation_deg),
            "lighting.elevation_deg",
            l.elevation_deg,
            "5 to 90 degrees",
        )?;
        check(
            l.azimuth_deg.is_finite(),
            "lighting.azimuth_deg",
            l.azimuth_deg,
            "a finite angle",
        )?;
        check(
            l.intensity.is_finite() && (0.0..=10.0).contains(&l.intensity),
            "lighting.intensity",
            l.intensity,
            "0 to 10",
        )?;
        check(
            l.ambient.is_finite() && (0.0..=10.0).contains(&l.ambient),
            "lighting.ambient",
            l.ambient,
            "0 to 10",
        )?;
        check(
            l.softness_deg.is_finite() && (0.0..=30.0).contains(&l.softness_deg),
            "lighting.softness_deg",
            l.softness_deg,
            "0 to 30 degrees",
        )?;
        check(
            l.drift.is_finite() && (0.0..=0.9).contains(&l.drift),
            "lighting.drift",
            l.drift,
            "0 to 0.9",
        )?;
        check(
            l.exposure.is_finite() && (0.01..=100.0).contains(&l.exposure),
            "lighting.exposure",
            l.exposure,
            "0.01 to 100",
        )?;
        let s = &self.sensor;
        check((1..=64).contains(&s.spp), "sensor.spp", s.spp, "1 to 64")?;
        check(
            s.read_noise.is_finite() && (0.0..=64.0).contains(&s.read_noise),
            "sensor.read_noise",
            s.read_noise,
            "0 to 64 levels",
        )?;
        check(
            s.shot_noise.is_finite() && (0.0..=64.0).contains(&s.shot_noise),
            "sensor.shot_noise",
            s.shot_noise,
            "0 to 64 levels",
        )?;
        check(
            s.gamma.is_finite() && (0.5..=4.0).contains(&s.gamma),
            "sensor.gamma",
            s.gamma,
            "0.5 to 4",
        )?;
        check(
            s.shutter.is_finite() && (0.0..=1.0).contains(&s.shutter),
            "sensor.shutter",
            s.shutter,
            "0 to 1",
        )?;
        check(
            (1..=16).contains(&s.time_samples) && s.time_samples <= s.spp,
            "sensor.time_samples",
            s.time_samples,
            "1 to 16 and at most sensor.spp",
        )?;
        check(
            s.jpeg_quality <= 100,
            "sensor.jpeg_quality",
            s.jpeg_quality,
            "0 (off) or 1 to 100",
        )?;
        let t = &self.typist;
        check(
            t.wpm.is_finite() && (1.0..=200.0).contains(&t.wpm),
            "typist.wpm",
            t.wpm,
            "1 to 200 words per minute",
        )?;
        check(
            t.jitter.is_finite() && (0.0..=1.0).contains(&t.jitter),
            "typist.jitter",
            t.jitter,
            "0 to 1",
        )?;
        check(
            t.hand_scale.is_finite() && (0.6..=1.5).contains(&t.hand_scale),
            "typist.hand_scale",
            t.hand_scale,
            "0.6 to 1.5",
        )?;
        check(
            t.backspace_rate.is_finite() && (0.0..=0.5).contains(&t.backspace_rate),
            "typist.backspace_rate",
            t.backspace_rate,
            "0 to 0.5",
        )?;
        check(
            ["right", "left", "alternate"].contains(&t.space_thumb.as_str()),
            "typist.space_thumb",
            &t.space_thumb,
            "\"right\", \"left\" or \"alternate\"",
        )?;
        check(
            t.start_delay_s.is_finite() && (0.0..=60.0).contains(&t.start_delay_s),
            "typist.start_delay_s",
            t.start_delay_s,
            "0 to 60 s",
        )?;
        check(
            t.hover_mm.is_finite() && (3.0..=60.0).contains(&t.hover_mm),
            "typist.hover_mm",
            t.hover_mm,
            "3 to 60 mm",
        )?;
        for (v, f) in [
            (t.hover_rate, "typist.hover_rate"),
            (t.desk_tap_rate, "typist.desk_tap_rate"),
            (t.leave_rate, "typist.leave_rate"),
        ] {
            check(v.is_finite() && (0.0..=0.5).contains(&v), f, v, "0 to 0.5")?;
        }
        check(
            t.hold_s[0].is_finite()
                && t.hold_s[1].is_finite()
                && 0.02 <= t.hold_s[0]
                && t.hold_s[0] <= t.hold_s[1]
                && t.hold_s[1] <= 2.0,
            "typist.hold_s",
            format!("{:?}", t.hold_s),
            "[min, max] with 0.02 ≤ min ≤ max ≤ 2 s",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_valid() {
        for n in BUILTIN_SCENARIOS {
            Scenario::builtin(n).unwrap().validate().unwrap();
        }
        assert!(Scenario::builtin("nope").is_err());
    }

    #[test]
    fn empty_file_is_the_default_and_fields_override() {
        let s = Scenario::from_toml("", "x.toml").unwrap();
        assert_eq!(s, Scenario::default());
        let s =
            Scenario::from_toml("[typist]\nwpm = 70\n[rig]\nbaseline_mm = 80", "x.toml").unwrap();
        assert_eq!(s.typist.wpm, 70.0);
        assert_eq!(s.rig.baseline_mm, 80.0);
        assert_eq!(s.rig.width, 640);
    }

    /// Errors name the field: unknown keys, wrong types and values out of range.
    #[test]
    fn parse_errors_name_the_field() {
        let e = Scenario::from_toml("[typist]\nwpn = 70", "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("wpn") && e.contains("a.toml"), "{e}");
        let e = Scenario::from_toml("[typist]\nwpm = \"fast\"", "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("wpm"), "{e}");
        let e = Scenario::from_toml("[rig]\ndistance_mm = 5", "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rig.distance_mm"), "{e}");
        let e = Scenario::from_toml("[sensor]\nspp = 0", "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sensor.spp"), "{e}");
        let e = Scenario::from_toml("[rig.left]\ndist = [1, 2]", "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dist"), "{e}");
    }
}
