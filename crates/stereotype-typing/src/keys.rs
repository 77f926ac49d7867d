//! Contact point → key.
//!
//! The point a camera sees is the fingertip's centre; the pad that touches the key lies slightly
//! toward the typist and below. [`KeyLookup`] shifts the point by a per-finger pad offset, then
//! takes the key under it, or the nearest key within `max_distance_mm` (fingers often land on a
//! key's edge), or nothing.

use stereotype_layout::{Finger, Key, Layout};

/// How a contact point is turned into a key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyLookup {
    /// Offset added to the fingertip position (mm, layout `u`, `v`) for fingers 2–5.
    pub pad_offset_mm: [f64; 2],
    /// Offset for thumbs, which touch with their side.
    pub thumb_offset_mm: [f64; 2],
    /// Largest distance from a key's edge still counted as that key (mm).
    pub max_distance_mm: f64,
}

impl Default for KeyLookup {
    fn default() -> Self {
        Self {
            pad_offset_mm: [0.0, 0.0],
            thumb_offset_mm: [0.0, 0.0],
            max_distance_mm: 6.0,
        }
    }
}

impl KeyLookup {
    /// The key pressed by `finger` at `pos_mm`, if any.
    #[must_use]
    pub fn key<'a>(&self, layout: &'a Layout, finger: Finger, pos_mm: [f64; 2]) -> Option<&'a Key> {
        let off = if finger.is_thumb() {
            self.thumb_offset_mm
        } else {
            self.pad_offset_mm
        };
        let (u, v) = (pos_mm[0] + off[0], pos_mm[1] + off[1]);
        if let Some(k) = layout.key_at(u, v) {
            return Some(k);
        }
        layout
            .nearest_key(u, v)
            .filter(|(_, d)| *d <= self.max_distance_mm)
            .map(|(k, _)| k)
    }
}
