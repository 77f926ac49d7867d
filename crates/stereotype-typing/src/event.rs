//! Key events, one JSON object per line (DESIGN.md §3):
//! `{"t_ms":…, "frame":…, "type":"press"|"release", "code":"KeyA", "label":"a", "finger":"L2",
//! "pos_mm":[u,v], "height_mm":…, "confidence":…}`.

use serde::{Deserialize, Serialize};

/// Whether a key went down or came up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// The key was pressed.
    Press,
    /// The key was released.
    Release,
}

/// One key event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyEvent {
    /// Time of the frame that decided the event (ms from the start of the input).
    pub t_ms: f64,
    /// That frame's index.
    pub frame: usize,
    /// Press or release.
    #[serde(rename = "type")]
    pub kind: EventKind,
    /// W3C `KeyboardEvent.code`.
    pub code: String,
    /// The key's legend.
    pub label: String,
    /// `L1`–`L5`, `R1`–`R5`.
    pub finger: String,
    /// Contact point in the layout plane (mm).
    pub pos_mm: [f64; 2],
    /// Fingertip height above the key tops at that frame (mm, + up).
    pub height_mm: f64,
    /// Confidence in `[0, 1]`.
    pub confidence: f64,
}

impl KeyEvent {
    /// The event as one line of JSON (no trailing newline).
    ///
    /// ```
    /// use stereotype_typing::{EventKind, KeyEvent};
    /// let e = KeyEvent { t_ms: 16.7, frame: 1, kind: EventKind::Press, code: "KeyA".into(),
    ///     label: "a".into(), finger: "L5".into(), pos_mm: [10.0, 20.0], height_mm: -2.0, confidence: 1.0 };
    /// assert!(e.to_json_line().starts_with(r#"{"t_ms":16.7,"frame":1,"type":"press","code":"KeyA""#));
    /// ```
    #[must_use]
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}
