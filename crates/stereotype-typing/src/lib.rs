//! The typing system's decision layers: fingertip heights above the keys become key presses,
//! key events, typed text and trigger actions, and are scored against ground truth.
//!
//! This crate holds the stages after the vision front end (rectification, keyboard registration,
//! depth and fingertips), which feed it one [`press::TipSample`] per finger per frame:
//!
//! - [`press`]: a per-finger state machine on height and vertical velocity with hysteresis —
//!   away, hover, rest (touching, not pressing), key travel, release — and tap dynamics for
//!   printed keyboards; a [`press::PressVerifier`] hook for a learned verifier.
//! - [`keys`]: contact point → key, with a finger-pad offset and a distance limit.
//! - [`event`]: key events as JSON Lines (DESIGN.md §3).
//! - [`text`]: text from key events, with Shift, Caps Lock and Backspace.
//! - [`trigger`]: user rules (key, chord or text pattern → action) read from TOML.
//! - [`score`]: DESIGN.md §4 typing metrics against a simulator's `truth.json`.
//! - [`session`]: the guided session — prompt → key strokes, alignment of typed presses with
//!   them, the press detector's input recorded and replayed to refit its thresholds.
//! - [`profile`]: the user profile a guided session saves and later runs load.
//!
//! # Example
//! ```
//! use stereotype_layout::{Finger, Hand, Layout};
//! use stereotype_typing::press::{PressDetector, PressParams, TipSample};
//! use stereotype_typing::text::TextBuilder;
//!
//! let layout = Layout::builtin("ansi-104")?;
//! let key = layout.key("KeyF").unwrap().clone();
//! let (u, v) = key.center();
//! let finger = Finger::new(Hand::Left, 2);
//! let mut det = PressDetector::new(PressParams::default())?;
//! let mut text = TextBuilder::default();
//! // A finger that comes down from 20 mm, pushes the key 4 mm down, and lifts again.
//! let heights = [20.0, 14.0, 8.0, 3.0, 0.0, -2.0, -4.0, -4.0, -2.0, 0.0, 6.0, 15.0];
//! let mut events = Vec::new();
//! for (i, h) in heights.iter().enumerate() {
//!     let s = TipSample { finger, pos_mm: [u, v], height_mm: *h, left_px: [f64::NAN; 2], reference_mm: 0.0, valid: true };
//!     det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut events);
//! }
//! for e in &events {
//!     text.apply(e, &layout);
//! }
//! assert_eq!(text.text(), "f");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod adapt;
mod error;
pub mod event;
pub mod keys;
pub mod landmarks;
pub mod motion;
pub mod overlay;
pub mod press;
pub mod profile;
pub mod recognizer;
pub mod rectify;
pub mod register;
pub mod score;
pub mod session;
pub mod source;
pub mod text;
pub mod tips;
pub mod track;
pub mod trigger;

pub use crate::error::TypingError;
pub use crate::event::{EventKind, KeyEvent};
