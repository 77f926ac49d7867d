//! Text from key events: Shift (either side, held), Caps Lock (letters only, toggles), Backspace;
//! chords with Control, Alt or Meta type nothing.

use stereotype_layout::Layout;

use crate::event::{EventKind, KeyEvent};

/// Builds the typed text from a stream of key events.
#[derive(Clone, Debug, Default)]
pub struct TextBuilder {
    text: String,
    shift: u8,
    command: u8,
    caps: bool,
}

fn is_shift(code: &str) -> bool {
    matches!(code, "ShiftLeft" | "ShiftRight")
}
fn is_command(code: &str) -> bool {
    matches!(
        code,
        "ControlLeft" | "ControlRight" | "AltLeft" | "AltRight" | "MetaLeft" | "MetaRight"
    )
}

impl TextBuilder {
    /// Applies one event; returns whether the text changed.
    ///
    /// ```
    /// use stereotype_layout::Layout;
    /// use stereotype_typing::{EventKind, KeyEvent, text::TextBuilder};
    /// let layout = Layout::builtin("ansi-104")?;
    /// let ev = |kind, code: &str| KeyEvent { t_ms: 0.0, frame: 0, kind, code: code.into(), label: String::new(),
    ///     finger: "L2".into(), pos_mm: [0.0, 0.0], height_mm: 0.0, confidence: 1.0 };
    /// let mut t = TextBuilder::default();
    /// for (k, c) in [(EventKind::Press, "ShiftLeft"), (EventKind::Press, "KeyH"), (EventKind::Release, "KeyH"),
    ///                (EventKind::Release, "ShiftLeft"), (EventKind::Press, "KeyI"), (EventKind::Press, "KeyX"),
    ///                (EventKind::Press, "Backspace"), (EventKind::Press, "Digit1")] {
    ///     t.apply(&ev(k, c), &layout);
    /// }
    /// assert_eq!(t.text(), "Hi1");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn apply(&mut self, e: &KeyEvent, layout: &Layout) -> bool {
        let code = e.code.as_str();
        match e.kind {
            EventKind::Release => {
                if is_shift(code) {
                    self.shift = self.shift.saturating_sub(1);
                } else if is_command(code) {
                    self.command = self.command.saturating_sub(1);
                }
                false
            }
            EventKind::Press => {
                if is_shift(code) {
                    self.shift = self.shift.saturating_add(1);
                    return false;
                }
                if is_command(code) {
                    self.command = self.command.saturating_add(1);
                    return false;
                }
                if code == "CapsLock" {
                    self.caps = !self.caps;
                    return false;
                }
                if self.command > 0 {
                    return false;
                }
                if code == "Backspace" {
                    return self.text.pop().is_some();
                }
                let Some(key) = layout.key(code) else {
                    return false;
                };
                let shift = self.shift > 0;
                let Some(mut c) = key.text(shift) else {
                    return false;
                };
                if self.caps && c.is_alphabetic() {
                    c = if shift {
                        c.to_lowercase().next().unwrap_or(c)
                    } else {
                        c.to_uppercase().next().unwrap_or(c)
                    };
                }
                self.text.push(c);
                true
            }
        }
    }

    /// The text so far.
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
    }
}
