//! Fingers (L1–L5, R1–R5, thumb = 1) and the touch-typing finger assignment.

use serde::{Deserialize, Serialize};

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Hand {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

impl Hand {
    /// The other hand.
    #[must_use]
    pub fn other(self) -> Hand {
        match self {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }
}

/// A finger, named as DESIGN.md §3: `L1`–`L5`, `R1`–`R5`, thumb = 1, little finger = 5.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Finger {
    /// The hand.
    pub hand: Hand,
    /// 1 = thumb, 2 = index, 3 = middle, 4 = ring, 5 = little finger.
    pub digit: u8,
}

impl Finger {
    /// All ten fingers in the order `L1 … L5, R1 … R5` (the order of ground-truth arrays).
    pub const ALL: [Finger; 10] = [
        Finger::new(Hand::Left, 1),
        Finger::new(Hand::Left, 2),
        Finger::new(Hand::Left, 3),
        Finger::new(Hand::Left, 4),
        Finger::new(Hand::Left, 5),
        Finger::new(Hand::Right, 1),
        Finger::new(Hand::Right, 2),
        Finger::new(Hand::Right, 3),
        Finger::new(Hand::Right, 4),
        Finger::new(Hand::Right, 5),
    ];

    /// A finger; `digit` outside 1..=5 is clamped into it.
    #[must_use]
    pub const fn new(hand: Hand, digit: u8) -> Finger {
        let digit = if digit < 1 {
            1
        } else if digit > 5 {
            5
        } else {
            digit
        };
        Finger { hand, digit }
    }

    /// Index in [`Finger::ALL`] (0..10).
    #[must_use]
    pub fn index(self) -> usize {
        let h = match self.hand {
            Hand::Left => 0,
            Hand::Right => 5,
        };
        h + usize::from(self.digit - 1)
    }

    /// Whether this is a thumb.
    #[must_use]
    pub fn is_thumb(self) -> bool {
        self.digit == 1
    }

    /// Parses `L1` … `R5` (case-insensitive).
    #[must_use]
    pub fn parse(s: &str) -> Option<Finger> {
        let b = s.as_bytes();
        if b.len() != 2 {
            return None;
        }
        let hand = match b[0].to_ascii_uppercase() {
            b'L' => Hand::Left,
            b'R' => Hand::Right,
            _ => return None,
        };
        let d = b[1].checked_sub(b'0')?;
        (1..=5).contains(&d).then_some(Finger { hand, digit: d })
    }
}

impl std::fmt::Display for Finger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = match self.hand {
            Hand::Left => 'L',
            Hand::Right => 'R',
        };
        write!(f, "{h}{}", self.digit)
    }
}

impl Serialize for Finger {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Finger {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Finger::parse(&s)
            .ok_or_else(|| serde::de::Error::custom(format!("`{s}`: expected L1–L5 or R1–R5")))
    }
}

const L: Hand = Hand::Left;
const R: Hand = Hand::Right;

/// The touch-typing finger table: `(code, hand, digit)`. The main block follows the standard
/// home-row method (ASDF / JKL;); the space bar goes to the right thumb (a typist may use
/// either thumb, see [`finger_for_code`]); the navigation block and arrows to the right hand;
/// the numeric keypad to the right hand with 4-5-6 as its home row and 0 on the thumb.
const FINGERS: &[(&str, Hand, u8)] = &[
    ("Escape", L, 5),
    ("F1", L, 4),
    ("F2", L, 3),
    ("F3", L, 2),
    ("F4", L, 2),
    ("F5", R, 2),
    ("F6", R, 2),
    ("F7", R, 3),
    ("F8", R, 4),
    ("F9", R, 5),
    ("F10", R, 5),
    ("F11", R, 5),
    ("F12", R, 5),
    ("Backquote", L, 5),
    ("Digit1", L, 5),
    ("Digit2", L, 4),
    ("Digit3", L, 3),
    ("Digit4", L, 2),
    ("Digit5", L, 2),
    ("Digit6", R, 2),
    ("Digit7", R, 2),
    ("Digit8", R, 3),
    ("Digit9", R, 4),
    ("Digit0", R, 5),
    ("Minus", R, 5),
    ("Equal", R, 5),
    ("Backspace", R, 5),
    ("Tab", L, 5),
    ("KeyQ", L, 5),
    ("KeyW", L, 4),
    ("KeyE", L, 3),
    ("KeyR", L, 2),
    ("KeyT", L, 2),
    ("KeyY", R, 2),
    ("KeyU", R, 2),
    ("KeyI", R, 3),
    ("KeyO", R, 4),
    ("KeyP", R, 5),
    ("BracketLeft", R, 5),
    ("BracketRight", R, 5),
    ("Backslash", R, 5),
    ("CapsLock", L, 5),
    ("KeyA", L, 5),
    ("KeyS", L, 4),
    ("KeyD", L, 3),
    ("KeyF", L, 2),
    ("KeyG", L, 2),
    ("KeyH", R, 2),
    ("KeyJ", R, 2),
    ("KeyK", R, 3),
    ("KeyL", R, 4),
    ("Semicolon", R, 5),
    ("Quote", R, 5),
    ("Enter", R, 5),
    ("ShiftLeft", L, 5),
    ("IntlBackslash", L, 5),
    ("KeyZ", L, 5),
    ("KeyX", L, 4),
    ("KeyC", L, 3),
    ("KeyV", L, 2),
    ("KeyB", L, 2),
    ("KeyN", R, 2),
    ("KeyM", R, 2),
    ("Comma", R, 3),
    ("Period", R, 4),
    ("Slash", R, 5),
    ("ShiftRight", R, 5),
    ("ControlLeft", L, 5),
    ("MetaLeft", L, 1),
    ("AltLeft", L, 1),
    ("Space", R, 1),
    ("AltRight", R, 1),
    ("MetaRight", R, 1),
    ("ContextMenu", R, 5),
    ("ControlRight", R, 5),
    ("PrintScreen", R, 2),
    ("ScrollLock", R, 3),
    ("Pause", R, 4),
    ("Insert", R, 2),
    ("Home", R, 3),
    ("PageUp", R, 4),
    ("Delete", R, 2),
    ("End", R, 3),
    ("PageDown", R, 4),
    ("ArrowUp", R, 3),
    ("ArrowLeft", R, 2),
    ("ArrowDown", R, 3),
    ("ArrowRight", R, 4),
    ("NumLock", R, 2),
    ("NumpadDivide", R, 3),
    ("NumpadMultiply", R, 4),
    ("NumpadSubtract", R, 5),
    ("Numpad7", R, 2),
    ("Numpad8", R, 3),
    ("Numpad9", R, 4),
    ("NumpadAdd", R, 5),
    ("Numpad4", R, 2),
    ("Numpad5", R, 3),
    ("Numpad6", R, 4),
    ("Numpad1", R, 2),
    ("Numpad2", R, 3),
    ("Numpad3", R, 4),
    ("NumpadEnter", R, 5),
    ("Numpad0", R, 1),
    ("NumpadDecimal", R, 4),
];

/// The touch-typing finger for a key code, or `None` for codes outside the table.
///
/// ```
/// use stereotype_layout::{Finger, finger_for_code};
/// assert_eq!(finger_for_code("KeyF").map(|f| f.to_string()).as_deref(), Some("L2"));
/// assert_eq!(finger_for_code("Space"), Finger::parse("R1"));
/// ```
#[must_use]
pub fn finger_for_code(code: &str) -> Option<Finger> {
    FINGERS
        .iter()
        .find(|(c, _, _)| *c == code)
        .map(|&(_, h, d)| Finger::new(h, d))
}

/// The home-row key of a finger in touch typing (`KeyA` for L5 … `Semicolon` for R5, `Space` for
/// both thumbs); on a layout without those keys (a keypad), R2–R4 rest on `Numpad4`–`Numpad6`,
/// R5 on `NumpadAdd` and R1 on `Numpad0`.
#[must_use]
pub fn home_code(finger: Finger, numpad: bool) -> &'static str {
    if numpad {
        return match (finger.hand, finger.digit) {
            (Hand::Right, 1) => "Numpad0",
            (Hand::Right, 2) => "Numpad4",
            (Hand::Right, 3) => "Numpad5",
            (Hand::Right, 4) => "Numpad6",
            (Hand::Right, _) => "NumpadAdd",
            (Hand::Left, _) => "",
        };
    }
    match (finger.hand, finger.digit) {
        (_, 1) => "Space",
        (Hand::Left, 2) => "KeyF",
        (Hand::Left, 3) => "KeyD",
        (Hand::Left, 4) => "KeyS",
        (Hand::Left, _) => "KeyA",
        (Hand::Right, 2) => "KeyJ",
        (Hand::Right, 3) => "KeyK",
        (Hand::Right, 4) => "KeyL",
        (Hand::Right, _) => "Semicolon",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for f in Finger::ALL {
            assert_eq!(Finger::parse(&f.to_string()), Some(f));
            assert_eq!(Finger::ALL[f.index()], f);
        }
        assert_eq!(Finger::parse("L6"), None);
        assert_eq!(Finger::parse("X1"), None);
        assert_eq!(Finger::parse("l3"), Some(Finger::new(Hand::Left, 3)));
    }

    #[test]
    fn home_row_keys_use_their_own_finger() {
        for f in Finger::ALL {
            let code = home_code(f, false);
            if f.is_thumb() {
                continue;
            }
            assert_eq!(finger_for_code(code), Some(f), "{code}");
        }
    }
}
