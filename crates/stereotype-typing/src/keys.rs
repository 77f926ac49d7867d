//! Contact point → key.
//!
//! The point a camera sees is the fingertip's centre; the pad that touches the key lies slightly
//! toward the typist and below. [`KeyLookup`] shifts the point by a per-finger pad offset, then
//! takes the key under it, or the nearest key within `max_distance_mm` (fingers often land on a
//! key's edge), or nothing. A thumb presses only the keys touch typing gives a thumb (Space,
//! Alt, Meta, Numpad 0) unless [`KeyLookup::thumb_keys_only`] is off: the top of a thumb's
//! silhouette is its side under the palm, and a thumb tip misread over the letter keys is far
//! more common than a thumb typing a letter.

use stereotype_layout::{Finger, Key, Layout, finger_for_code};

/// How a contact point is turned into a key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyLookup {
    /// Offset added to the fingertip position (mm, layout `u`, `v`) for fingers 2–5.
    pub pad_offset_mm: [f64; 2],
    /// Offset for thumbs, which touch with their side.
    pub thumb_offset_mm: [f64; 2],
    /// Largest distance from a key's edge still counted as that key (mm).
    pub max_distance_mm: f64,
    /// Thumbs press thumb keys only (default true).
    pub thumb_keys_only: bool,
}

impl Default for KeyLookup {
    fn default() -> Self {
        Self {
            pad_offset_mm: [0.0, 0.0],
            thumb_offset_mm: [0.0, 0.0],
            max_distance_mm: 6.0,
            thumb_keys_only: true,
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
        let key = layout.key_at(u, v).or_else(|| {
            layout
                .nearest_key(u, v)
                .filter(|(_, d)| *d <= self.max_distance_mm)
                .map(|(k, _)| k)
        })?;
        let thumb_key = || finger_for_code(&key.code).is_some_and(|f| f.is_thumb());
        if finger.is_thumb() && self.thumb_keys_only && !thumb_key() {
            return None;
        }
        Some(key)
    }
}

#[cfg(test)]
mod tests {
    //! Key centres of the built-in ANSI layout: exact lookups, no tolerance needed.
    use super::*;
    use stereotype_layout::Hand;

    #[test]
    fn thumbs_press_thumb_keys_only() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (mu, mv) = layout.key("KeyM").unwrap().center();
        let (su, sv) = layout.key("Space").unwrap().center();
        let thumb = Finger::new(Hand::Right, 1);
        let index = Finger::new(Hand::Right, 2);
        let l = KeyLookup::default();
        assert_eq!(l.key(&layout, index, [mu, mv]).unwrap().code, "KeyM");
        assert!(l.key(&layout, thumb, [mu, mv]).is_none());
        assert_eq!(l.key(&layout, thumb, [su, sv]).unwrap().code, "Space");
        let any = KeyLookup {
            thumb_keys_only: false,
            ..l
        };
        assert_eq!(any.key(&layout, thumb, [mu, mv]).unwrap().code, "KeyM");
    }
}
