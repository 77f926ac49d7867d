//! Patches, labels and samples.

use serde::{Deserialize, Serialize};
use stereotype_core::Image;

/// Side of a square patch, px (the network's default input).
pub const PATCH_SIZE: usize = 64;

/// Grey value of the height channel that means "no relief" (disparity equal to the patch median).
pub const HEIGHT_ZERO: u8 = 128;

/// A two-channel patch around a fingertip: the rectified left grey image and a height channel.
///
/// The height channel holds `HEIGHT_ZERO + gain·(d − median d)` clamped to `0..=255`, where `d`
/// is the stereo disparity in the patch (px) and the median is taken over its valid pixels;
/// invalid disparities store [`HEIGHT_ZERO`]. See `docs/algorithms/learn.md`.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Rectified left image, grey.
    pub grey: Image<u8>,
    /// Relative disparity channel (same size as `grey`).
    pub height: Image<u8>,
}

impl Patch {
    /// A patch of side `size` filled with mid grey and zero relief.
    #[must_use]
    pub fn blank(size: usize) -> Self {
        Self {
            grey: Image::filled(size, size, 128),
            height: Image::filled(size, size, HEIGHT_ZERO),
        }
    }

    /// Side of the patch, px (both channels have it when the patch is well formed).
    #[must_use]
    pub fn size(&self) -> usize {
        self.grey.width()
    }

    /// Whether both channels are `size`×`size`.
    #[must_use]
    pub fn is_square(&self, size: usize) -> bool {
        self.grey.width() == size
            && self.grey.height() == size
            && self.height.width() == size
            && self.height.height() == size
    }
}

/// What a fingertip is doing in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PressLabel {
    /// Above the keys, not touching (truth `contact: "none"`).
    Hover,
    /// Touching a key top without pressing it (truth `contact: "touch"`).
    Rest,
    /// Pressing a key down (truth `contact: "press"`).
    Press,
}

impl PressLabel {
    /// All labels in class-index order.
    pub const ALL: [PressLabel; 3] = [PressLabel::Hover, PressLabel::Rest, PressLabel::Press];

    /// Class index used by the network (hover 0, rest 1, press 2).
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The label of a class index.
    #[must_use]
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// Lower-case name (`hover`, `rest`, `press`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            PressLabel::Hover => "hover",
            PressLabel::Rest => "rest",
            PressLabel::Press => "press",
        }
    }

    /// The label of a truth.json `contact` value (`none`, `touch`, `press`).
    #[must_use]
    pub fn from_contact(contact: &str) -> Option<Self> {
        match contact {
            "none" => Some(PressLabel::Hover),
            "touch" => Some(PressLabel::Rest),
            "press" => Some(PressLabel::Press),
            _ => None,
        }
    }
}

/// Which hand a fingertip belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    /// Left hand (fingers L1–L5).
    Left,
    /// Right hand (fingers R1–R5).
    Right,
}

impl Hand {
    /// The other hand (what a horizontal mirror turns this one into).
    #[must_use]
    pub fn mirrored(self) -> Self {
        match self {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }

    /// The hand of a finger name (`L1`…`L5` → left, `R1`…`R5` → right).
    #[must_use]
    pub fn of_finger(finger: &str) -> Option<Self> {
        match finger.as_bytes().first() {
            Some(b'L') => Some(Hand::Left),
            Some(b'R') => Some(Hand::Right),
            _ => None,
        }
    }
}

/// A labelled patch.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The two-channel patch.
    pub patch: Patch,
    /// Its label.
    pub label: PressLabel,
    /// The hand of the fingertip (mirrored by a horizontal flip).
    pub hand: Hand,
    /// Finger name (`L2` …); a flip swaps the `L`/`R` prefix with the hand.
    pub finger: String,
}

/// The finger name with its hand swapped (`L2` ↔ `R2`); other names unchanged.
#[must_use]
pub fn mirrored_finger(finger: &str) -> String {
    let mut s = finger.to_string();
    match finger.as_bytes().first() {
        Some(b'L') => s.replace_range(0..1, "R"),
        Some(b'R') => s.replace_range(0..1, "L"),
        _ => {}
    }
    s
}
