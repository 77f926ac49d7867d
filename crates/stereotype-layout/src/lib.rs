//! Keyboard layouts for Stereotype: key rectangles in millimetres, the built-in layouts, import of
//! keyboard-layout-editor (KLE) and QMK `info.json` files, point → key look-up and the
//! touch-typing finger assignment.
//!
//! Conventions (DESIGN.md §3): the layout plane has `u` to the right and `v` toward the typist,
//! origin at the top-left corner of the top-left key, in millimetres; one key unit (1u) is
//! [`UNIT_MM`] = 19.05 mm. Keys are named by their W3C `KeyboardEvent.code` (`KeyA`, `Space`,
//! `ShiftLeft` …) and carry the US legend (`label`, `shifted`).
//!
//! # Example
//! ```
//! use stereotype_layout::{Layout, UNIT_MM};
//!
//! let kb = Layout::builtin("ansi-104")?;
//! assert_eq!(kb.keys().len(), 104);
//! let a = kb.key("KeyA").unwrap();
//! // The centre of `A` is 1.75u + 0.5u from the left edge.
//! assert!((a.center().0 - 2.25 * UNIT_MM).abs() < 1e-9);
//! assert_eq!(kb.key_at(a.center().0, a.center().1).map(|k| k.code.as_str()), Some("KeyA"));
//! # Ok::<(), stereotype_layout::LayoutError>(())
//! ```
//!
//! # Modules
//! - built-in layouts: [`Layout::builtin`], [`BUILTIN_NAMES`];
//! - files: [`Layout::load`] reads our own `layout.json`, KLE raw JSON and QMK `info.json`;
//! - fingers: [`Finger`], [`finger_for_code`], [`home_code`].

mod builtin;
mod error;
mod finger;
mod import;
mod labels;
pub mod print;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::builtin::BUILTIN_NAMES;
pub use crate::error::LayoutError;
pub use crate::finger::{Finger, Hand, finger_for_code, home_code};

/// One key unit in millimetres (the pitch of a standard keyboard).
pub const UNIT_MM: f64 = 19.05;

/// An axis-aligned rectangle in the layout plane, in millimetres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RectMm {
    /// Left edge.
    pub u: f64,
    /// Top edge (far from the typist).
    pub v: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
}

impl RectMm {
    /// Whether `(u, v)` lies inside (left/top edges included, right/bottom excluded).
    #[must_use]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= self.u && u < self.u + self.w && v >= self.v && v < self.v + self.h
    }
    /// The centre.
    #[must_use]
    pub fn center(&self) -> (f64, f64) {
        (self.u + 0.5 * self.w, self.v + 0.5 * self.h)
    }
    /// Distance from `(u, v)` to the rectangle (0 inside).
    #[must_use]
    pub fn distance(&self, u: f64, v: f64) -> f64 {
        let du = (self.u - u).max(0.0).max(u - (self.u + self.w));
        let dv = (self.v - v).max(0.0).max(v - (self.v + self.h));
        du.hypot(dv)
    }
}

/// One key: its code, legends, footprint and touch-typing finger.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Key {
    /// W3C `KeyboardEvent.code` (`KeyA`, `Space` …); `Unidentified` when an imported legend
    /// could not be recognised.
    pub code: String,
    /// The legend: the character typed without Shift for printing keys (`a`, `1`, `;`), the
    /// key's name otherwise (`Shift`, `Enter`).
    pub label: String,
    /// The character typed with Shift, where it differs (`A`, `!`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shifted: Option<String>,
    /// The footprint of the key (the full pitch cell, caps are drawn smaller).
    pub rect: RectMm,
    /// A second rectangle for keys that are not rectangles (the ISO Enter's upper part).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rect2: Option<RectMm>,
    /// The finger that presses it in touch typing, where the table knows the code.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger: Option<Finger>,
}

impl Key {
    /// A key with the US legend and touch-typing finger of `code`.
    #[must_use]
    pub fn new(code: &str, rect: RectMm) -> Key {
        let (label, shifted) = labels::legend(code);
        Key {
            code: code.to_string(),
            label,
            shifted,
            rect,
            rect2: None,
            finger: finger_for_code(code),
        }
    }
    /// The centre of the main rectangle.
    #[must_use]
    pub fn center(&self) -> (f64, f64) {
        self.rect.center()
    }
    /// Whether `(u, v)` lies on the key.
    #[must_use]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        self.rect.contains(u, v) || self.rect2.is_some_and(|r| r.contains(u, v))
    }
    /// The character this key types, with or without Shift: one-character labels, a space for
    /// `Space`, a newline for the Enter keys, a tab for `Tab`; `None` for the other keys.
    #[must_use]
    pub fn text(&self, shift: bool) -> Option<char> {
        match self.code.as_str() {
            "Space" => return Some(' '),
            "Enter" | "NumpadEnter" => return Some('\n'),
            "Tab" => return Some('\t'),
            _ => {}
        }
        let s = if shift {
            self.shifted.as_deref().unwrap_or(&self.label)
        } else {
            &self.label
        };
        let mut it = s.chars();
        match (it.next(), it.next()) {
            (Some(c), None) => Some(c),
            _ => None,
        }
    }
}

/// A keyboard layout: named keys in millimetres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// The layout's name (`ansi-104`, or the file stem of an import).
    pub name: String,
    /// Millimetres per key unit this layout was built with (always [`UNIT_MM`] for now).
    pub unit_mm: f64,
    keys: Vec<Key>,
}

impl Layout {
    /// A layout from keys; the name is free text.
    #[must_use]
    pub fn from_keys(name: &str, keys: Vec<Key>) -> Layout {
        Layout {
            name: name.to_string(),
            unit_mm: UNIT_MM,
            keys,
        }
    }

    /// A built-in layout by name (see [`BUILTIN_NAMES`]).
    ///
    /// # Errors
    /// [`LayoutError::UnknownLayout`] for any other name.
    pub fn builtin(name: &str) -> Result<Layout, LayoutError> {
        builtin::build(name).ok_or_else(|| LayoutError::UnknownLayout {
            name: name.to_string(),
            expected: BUILTIN_NAMES.join(", "),
        })
    }

    /// A built-in name, or else a file for [`Layout::load`].
    ///
    /// # Errors
    /// As [`Layout::load`]; a name that is neither a built-in nor an existing file is
    /// [`LayoutError::UnknownLayout`].
    pub fn resolve(name_or_path: &str) -> Result<Layout, LayoutError> {
        if let Some(l) = builtin::build(name_or_path) {
            return Ok(l);
        }
        let p = Path::new(name_or_path);
        if p.exists() {
            Layout::load(p)
        } else {
            Err(LayoutError::UnknownLayout {
                name: name_or_path.to_string(),
                expected: BUILTIN_NAMES.join(", "),
            })
        }
    }

    /// Reads a layout file: our own `layout.json` (an object with `keys`), QMK `info.json` (an
    /// object with `layouts`) or KLE raw JSON (an array of rows). The format is told by content.
    ///
    /// # Errors
    /// The file cannot be read, is not JSON, or a field is missing or of the wrong type (the
    /// error names the file and the field).
    pub fn load(path: impl AsRef<Path>) -> Result<Layout, LayoutError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| LayoutError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let name = path.file_stem().map_or_else(
            || "layout".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        Layout::parse(&text, &name, path)
    }

    /// [`Layout::load`] on text already in memory; `path` is used in error messages only.
    ///
    /// # Errors
    /// As [`Layout::load`].
    pub fn parse(text: &str, name: &str, path: &Path) -> Result<Layout, LayoutError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| LayoutError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        match &v {
            serde_json::Value::Array(_) => import::kle(&v, name, path),
            serde_json::Value::Object(o) if o.contains_key("layouts") => {
                import::qmk(&v, name, path)
            }
            serde_json::Value::Object(o) if o.contains_key("keys") => serde_json::from_value(v)
                .map_err(|e| LayoutError::Field {
                    path: path.to_path_buf(),
                    field: "keys".into(),
                    expected: e.to_string(),
                }),
            _ => Err(LayoutError::Field {
                path: path.to_path_buf(),
                field: "(top level)".into(),
                expected: "a KLE array of rows, a QMK object with `layouts`, or a layout.json \
                           object with `keys`"
                    .into(),
            }),
        }
    }

    /// This layout as `layout.json` text (the format [`Layout::load`] reads back).
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// All keys, in layout order (rows top to bottom, left to right).
    #[must_use]
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// The key with this code.
    #[must_use]
    pub fn key(&self, code: &str) -> Option<&Key> {
        self.keys.iter().find(|k| k.code == code)
    }

    /// The key under the point `(u, v)` mm, if any.
    #[must_use]
    pub fn key_at(&self, u: f64, v: f64) -> Option<&Key> {
        self.keys.iter().find(|k| k.contains(u, v))
    }

    /// The key nearest to `(u, v)` with its distance in mm (0 when the point is on a key).
    #[must_use]
    pub fn nearest_key(&self, u: f64, v: f64) -> Option<(&Key, f64)> {
        self.keys
            .iter()
            .map(|k| {
                let d = k
                    .rect
                    .distance(u, v)
                    .min(k.rect2.map_or(f64::INFINITY, |r| r.distance(u, v)));
                (k, d)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The key that types `c`, and whether Shift is needed (`'A'` → (`KeyA`, true)). Main-block
    /// keys win over the keypad, shifted or not (`'+'` is Shift + `=` where there is a main
    /// block, the keypad's `+` on a keypad); among them an unshifted key wins.
    #[must_use]
    pub fn key_for_char(&self, c: char) -> Option<(&Key, bool)> {
        let pick = |keypad: bool, shift: bool| {
            self.keys.iter().find(|k| {
                k.code.starts_with("Numpad") == keypad
                    && k.text(shift) == Some(c)
                    && (!shift || k.text(false) != Some(c))
            })
        };
        [(false, false), (false, true), (true, false), (true, true)]
            .into_iter()
            .find_map(|(keypad, shift)| pick(keypad, shift).map(|k| (k, shift)))
    }

    /// The bounding box of all keys (`u`, `v` of the top-left corner, width, height).
    #[must_use]
    pub fn bounds(&self) -> RectMm {
        let (mut u0, mut v0, mut u1, mut v1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for r in self
            .keys
            .iter()
            .flat_map(|k| std::iter::once(k.rect).chain(k.rect2))
        {
            u0 = u0.min(r.u);
            v0 = v0.min(r.v);
            u1 = u1.max(r.u + r.w);
            v1 = v1.max(r.v + r.h);
        }
        if self.keys.is_empty() {
            return RectMm {
                u: 0.0,
                v: 0.0,
                w: 0.0,
                h: 0.0,
            };
        }
        RectMm {
            u: u0,
            v: v0,
            w: u1 - u0,
            h: v1 - v0,
        }
    }

    /// Whether this is a keypad-only layout (no letter keys): fingers rest on 4-5-6 then.
    #[must_use]
    pub fn is_numpad(&self) -> bool {
        self.key("KeyA").is_none() && self.key("Numpad5").is_some()
    }
}
