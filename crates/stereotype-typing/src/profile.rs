//! A user profile: what a guided session (`stereotype type --learn`) learned about one person on
//! one camera — the press thresholds refitted to their typing and, optionally, a press
//! verifier fine-tuned on their fingertips — saved as `profile.json` in a folder that later runs
//! load (`stereotype type --profile DIR`).
//!
//! The file is versioned ([`PROFILE_VERSION`]) and read strictly: an unknown field, a missing
//! one, another format or version, or a threshold out of range is an error naming the file and
//! the field.
//!
//! ```
//! use stereotype_typing::press::PressParams;
//! use stereotype_typing::profile::{RigFingerprint, UserProfile};
//! let dir = tempfile::tempdir()?;
//! let p = UserProfile::new("ansi-104", &PressParams::default(), RigFingerprint { fx_px: 600.0, baseline_mm: 60.0 });
//! p.save(dir.path())?;
//! let back = UserProfile::load(dir.path())?;
//! assert_eq!(back.press_params(&PressParams::default())?, PressParams::default());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::TypingError;
use crate::press::{KeyboardKind, PressParams};

/// The `format` value of a profile file.
pub const PROFILE_FORMAT: &str = "stereotype-user-profile";
/// The profile file version this build reads and writes.
pub const PROFILE_VERSION: u32 = 1;
/// The profile's file name inside its folder.
pub const PROFILE_FILE: &str = "profile.json";

/// The press thresholds a profile sets, by keyboard kind (the other fields of
/// [`PressParams`] keep their defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "keyboard", rename_all = "snake_case", deny_unknown_fields)]
pub enum PressThresholds {
    /// A keyboard with key travel.
    Mechanical {
        /// [`KeyboardKind::Mechanical::press_depth_mm`].
        press_depth_mm: f64,
        /// [`KeyboardKind::Mechanical::release_depth_mm`].
        release_depth_mm: f64,
        /// [`PressParams::min_stroke_mm`].
        min_stroke_mm: f64,
        /// [`PressParams::confirm_ms`].
        confirm_ms: f64,
    },
    /// A printed keyboard.
    Printed {
        /// [`KeyboardKind::Printed::contact_mm`].
        contact_mm: f64,
        /// [`KeyboardKind::Printed::release_mm`].
        release_mm: f64,
        /// [`KeyboardKind::Printed::min_tap_speed_mm_s`].
        min_tap_speed_mm_s: f64,
        /// [`PressParams::min_stroke_mm`].
        min_stroke_mm: f64,
        /// [`PressParams::confirm_ms`].
        confirm_ms: f64,
    },
}

impl PressThresholds {
    /// The thresholds of `p`.
    #[must_use]
    pub fn of(p: &PressParams) -> Self {
        match p.keyboard {
            KeyboardKind::Mechanical {
                press_depth_mm,
                release_depth_mm,
            } => Self::Mechanical {
                press_depth_mm,
                release_depth_mm,
                min_stroke_mm: p.min_stroke_mm,
                confirm_ms: p.confirm_ms,
            },
            KeyboardKind::Printed {
                contact_mm,
                release_mm,
                min_tap_speed_mm_s,
                ..
            } => Self::Printed {
                contact_mm,
                release_mm,
                min_tap_speed_mm_s,
                min_stroke_mm: p.min_stroke_mm,
                confirm_ms: p.confirm_ms,
            },
        }
    }

    /// Whether these are for a printed keyboard.
    #[must_use]
    pub fn printed(&self) -> bool {
        matches!(self, Self::Printed { .. })
    }

    /// `base` with these thresholds (every other field from `base`; the tap window and the
    /// landings from the defaults of this kind when `base` is of the other kind).
    #[must_use]
    pub fn apply(&self, base: &PressParams) -> PressParams {
        match *self {
            Self::Mechanical {
                press_depth_mm,
                release_depth_mm,
                min_stroke_mm,
                confirm_ms,
            } => PressParams {
                keyboard: KeyboardKind::Mechanical {
                    press_depth_mm,
                    release_depth_mm,
                },
                min_stroke_mm,
                confirm_ms,
                landing: match base.keyboard {
                    KeyboardKind::Mechanical { .. } => base.landing,
                    KeyboardKind::Printed { .. } => PressParams::default().landing,
                },
                ..*base
            },
            Self::Printed {
                contact_mm,
                release_mm,
                min_tap_speed_mm_s,
                min_stroke_mm,
                confirm_ms,
            } => {
                // What the profile does not hold comes from `base`, or from the printed
                // defaults when `base` is for keys with travel.
                let printed = PressParams::printed();
                let (kind, landing) = match base.keyboard {
                    KeyboardKind::Printed { .. } => (base.keyboard, base.landing),
                    KeyboardKind::Mechanical { .. } => (printed.keyboard, printed.landing),
                };
                let (tap_window_ms, thumb_lift_mm) = match kind {
                    KeyboardKind::Printed {
                        tap_window_ms,
                        thumb_lift_mm,
                        ..
                    } => (tap_window_ms, thumb_lift_mm),
                    KeyboardKind::Mechanical { .. } => unreachable!("printed() is printed"),
                };
                PressParams {
                    keyboard: KeyboardKind::Printed {
                        contact_mm,
                        release_mm,
                        min_tap_speed_mm_s,
                        tap_window_ms,
                        thumb_lift_mm,
                    },
                    min_stroke_mm,
                    confirm_ms,
                    landing,
                    ..*base
                }
            }
        }
    }
}

/// The camera a profile was learned with (a later run on another camera is warned about:
/// heights, and so thresholds, depend on the depth resolution).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFingerprint {
    /// Rectified focal length (px).
    pub fx_px: f64,
    /// Baseline (mm).
    pub baseline_mm: f64,
}

impl RigFingerprint {
    /// Whether `other` is the same camera to within 5 % in focal length and baseline.
    #[must_use]
    pub fn matches(&self, other: &RigFingerprint) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 0.05 * a.abs().max(b.abs());
        close(self.fx_px, other.fx_px) && close(self.baseline_mm, other.baseline_mm)
    }
}

/// The fine-tuned press verifier of a profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileVerifier {
    /// The model folder, relative to the profile folder.
    pub model: String,
    /// Press probability below which a candidate is vetoed.
    pub threshold: f64,
    /// Whether later runs use it: only when it reduced the session's key errors.
    pub enabled: bool,
    /// Key errors on the session's held-out part without the verifier.
    pub heldout_errors_without: usize,
    /// Key errors on the held-out part with it.
    pub heldout_errors_with: usize,
    /// Patches it was fine-tuned on (press, rest, hover).
    pub train_counts: [usize; 3],
}

/// What the guided session measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionSummary {
    /// Frames processed.
    pub frames: usize,
    /// Key strokes prompted.
    pub prompt_strokes: usize,
    /// Key presses typed with the thresholds the session ran with.
    pub presses: usize,
    /// Key errors (extra, wrong, missed) with the thresholds the session ran with.
    pub errors_before: usize,
    /// Key errors with the refitted thresholds.
    pub errors_after: usize,
    /// The prompt.
    pub prompt: String,
}

/// A user profile (`profile.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserProfile {
    /// Always [`PROFILE_FORMAT`].
    pub format: String,
    /// Always [`PROFILE_VERSION`] for files this build writes.
    pub version: u32,
    /// The layout typed on in the session.
    pub layout: String,
    /// The press thresholds.
    pub press: PressThresholds,
    /// The camera.
    pub rig: RigFingerprint,
    /// The fine-tuned verifier, if the session trained one.
    pub verifier: Option<ProfileVerifier>,
    /// What the session measured.
    pub session: SessionSummary,
}

impl UserProfile {
    /// A profile with `press`'s thresholds and nothing else learned.
    #[must_use]
    pub fn new(layout: &str, press: &PressParams, rig: RigFingerprint) -> Self {
        Self {
            format: PROFILE_FORMAT.to_string(),
            version: PROFILE_VERSION,
            layout: layout.to_string(),
            press: PressThresholds::of(press),
            rig,
            verifier: None,
            session: SessionSummary::default(),
        }
    }

    /// The press parameters for a run: `base` (the defaults for the keyboard kind registered)
    /// with this profile's thresholds, validated.
    ///
    /// # Errors
    /// Thresholds out of range ([`PressParams::validate`]).
    pub fn press_params(&self, base: &PressParams) -> Result<PressParams, TypingError> {
        let p = self.press.apply(base);
        p.validate()?;
        Ok(p)
    }

    /// The verifier's model folder, if the profile has an enabled one.
    #[must_use]
    pub fn verifier_dir(&self, dir: &Path) -> Option<(PathBuf, f64)> {
        self.verifier
            .as_ref()
            .filter(|v| v.enabled)
            .map(|v| (dir.join(&v.model), v.threshold))
    }

    /// Writes `DIR/profile.json` (creating `DIR`).
    ///
    /// # Errors
    /// [`TypingError::Io`].
    pub fn save(&self, dir: &Path) -> Result<(), TypingError> {
        let path = dir.join(PROFILE_FILE);
        let io = |source| TypingError::Io {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let text = serde_json::to_string_pretty(self).map_err(|e| io(std::io::Error::other(e)))?;
        std::fs::write(&path, text + "\n").map_err(io)
    }

    /// Reads `DIR/profile.json` and checks its format, version and thresholds.
    ///
    /// # Errors
    /// [`TypingError::Io`] when it cannot be read; [`TypingError::BadFile`] naming the field
    /// that is wrong.
    pub fn load(dir: &Path) -> Result<Self, TypingError> {
        let path = dir.join(PROFILE_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| TypingError::Io {
            path: path.clone(),
            source,
        })?;
        let bad = |field: String, expected: String| TypingError::BadFile {
            path: path.clone(),
            field,
            expected,
        };
        // Format and version first, so a file of another kind or version says so rather
        // than failing on a field it happens to lack.
        let head: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| bad(format!("line {}", e.line()), format!("JSON ({e})")))?;
        if head.get("format").and_then(|v| v.as_str()) != Some(PROFILE_FORMAT) {
            return Err(bad(
                "format".into(),
                format!("\"{PROFILE_FORMAT}\" (a folder written by `stereotype type --learn`)"),
            ));
        }
        let version = head.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(PROFILE_VERSION)) {
            return Err(bad(
                "version".into(),
                format!(
                    "{PROFILE_VERSION} (this build), found {}; run the guided session again",
                    version.map_or("none".to_string(), |v| v.to_string())
                ),
            ));
        }
        let p: UserProfile = serde_json::from_str(&text)
            .map_err(|e| bad(format!("line {}", e.line()), e.to_string()))?;
        let base = if p.press.printed() {
            PressParams::printed()
        } else {
            PressParams::default()
        };
        p.press_params(&base)
            .map_err(|e| bad("press".into(), e.to_string()))?;
        if let Some(v) = &p.verifier
            && !(v.threshold >= 0.0 && v.threshold <= 1.0)
        {
            return Err(bad(
                "verifier.threshold".into(),
                format!("a probability 0..=1, found {}", v.threshold),
            ));
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> UserProfile {
        let mut p = UserProfile::new(
            "ansi-104",
            &PressParams::printed(),
            RigFingerprint {
                fx_px: 700.0,
                baseline_mm: 60.0,
            },
        );
        p.verifier = Some(ProfileVerifier {
            model: "press-model".into(),
            threshold: 0.3,
            enabled: true,
            heldout_errors_without: 3,
            heldout_errors_with: 1,
            train_counts: [10, 20, 30],
        });
        p
    }

    #[test]
    fn round_trips_and_applies() {
        let dir = tempfile::tempdir().unwrap();
        let p = sample();
        p.save(dir.path()).unwrap();
        let back = UserProfile::load(dir.path()).unwrap();
        assert_eq!(back, p);
        // Printed thresholds onto mechanical defaults give a printed detector.
        let q = back.press_params(&PressParams::default()).unwrap();
        assert_eq!(q, PressParams::printed());
        // And mechanical thresholds onto printed defaults a mechanical one (its landings too:
        // the knuckle's stroke includes the key travel).
        let fp = RigFingerprint {
            fx_px: 700.0,
            baseline_mm: 60.0,
        };
        let m = UserProfile::new("ansi-104", &PressParams::default(), fp);
        assert_eq!(
            m.press.apply(&PressParams::printed()),
            PressParams::default()
        );
        let (model, thr) = back.verifier_dir(dir.path()).unwrap();
        assert_eq!((model, thr), (dir.path().join("press-model"), 0.3));
    }

    #[test]
    fn bad_files_name_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let p = sample();
        p.save(dir.path()).unwrap();
        let path = dir.path().join(PROFILE_FILE);
        let good = std::fs::read_to_string(&path).unwrap();
        let check = |text: String, want: &str| {
            std::fs::write(&path, text).unwrap();
            let e = UserProfile::load(dir.path()).unwrap_err().to_string();
            assert!(e.contains(want), "{e} lacks {want}");
        };
        check(good.replace("\"version\": 1", "\"version\": 7"), "version");
        check(good.replace(PROFILE_FORMAT, "something-else"), "format");
        check(good.replace("\"layout\"", "\"layuot\""), "layuot");
        check(
            good.replace("\"contact_mm\": 1.0", "\"contact_mm\": 42.0"),
            "contact_mm",
        );
        check(
            good.replace("\"threshold\": 0.3", "\"threshold\": 3.0"),
            "verifier.threshold",
        );
        check("{".into(), "JSON");
        let missing = UserProfile::load(&dir.path().join("nope")).unwrap_err();
        assert!(matches!(missing, TypingError::Io { .. }));
    }

    #[test]
    fn fingerprints_tolerate_five_percent() {
        let a = RigFingerprint {
            fx_px: 700.0,
            baseline_mm: 60.0,
        };
        assert!(a.matches(&RigFingerprint {
            fx_px: 720.0,
            baseline_mm: 61.0
        }));
        assert!(!a.matches(&RigFingerprint {
            fx_px: 700.0,
            baseline_mm: 75.0
        }));
    }
}
