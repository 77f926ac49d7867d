//! Typing metrics against ground truth (DESIGN.md §4).
//!
//! A predicted press matches a true press of any key when their times differ by at most
//! `window_ms` (80 ms); each is matched at most once, closest pairs first, a pair with the same
//! key preferred over one without. From the matches: precision, recall, F1; key accuracy (share
//! of matched presses with the right key); false presses per 100 true keys; latency from the
//! true contact frame to the frame that emitted the event. The text is scored by its character
//! error rate: Levenshtein distance / length of the true text.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::TypingError;
use crate::event::{EventKind, KeyEvent};

/// One true key press.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct TruthPress {
    /// W3C code.
    pub code: String,
    /// `L1`–`R5`.
    pub finger: String,
    /// When the pad first touched the key (ms).
    pub contact_ms: f64,
    /// When the key was back up (ms).
    pub release_ms: f64,
    /// The first frame at or after the contact.
    pub contact_frame: usize,
}

/// The parts of a `truth.json` the scorer reads.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Truth {
    /// Frames per second of the recording.
    pub fps: f64,
    /// The text as typed (after Shift and Backspace).
    pub text: String,
    /// Every press, in contact order.
    pub presses: Vec<TruthPress>,
}

impl Truth {
    /// Reads the fields the scorer needs from a `truth.json`.
    ///
    /// # Errors
    /// I/O failure, or a file that is not a truth file (the message names the field).
    pub fn read(path: impl AsRef<Path>) -> Result<Self, TypingError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TypingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| TypingError::BadFile {
            path: path.to_path_buf(),
            field: format!("line {} column {}", e.line(), e.column()),
            expected: e.to_string(),
        })
    }
}

/// The metrics of one recording (keys as in DESIGN.md §7's `eval typing`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TypingScore {
    /// Matched / predicted presses.
    pub precision: f64,
    /// Matched / true presses.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Matched presses with the right key / matched presses.
    pub key_accuracy: f64,
    /// Levenshtein distance / true text length.
    pub cer: f64,
    /// Unmatched predicted presses per 100 true presses.
    pub false_per_100: f64,
    /// Median latency of matched presses (frames).
    pub latency_median_frames: f64,
    /// 95th percentile latency (frames, nearest rank).
    pub latency_p95_frames: f64,
    /// Predicted presses.
    pub predicted: usize,
    /// True presses.
    pub truth: usize,
    /// Matched pairs.
    pub matched: usize,
}

/// Edit distance between two strings, in characters.
///
/// ```
/// assert_eq!(stereotype_typing::score::levenshtein("kitten", "sitting"), 3);
/// ```
#[must_use]
pub fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Matches the press events to the true presses: per press event (in the order of `events`,
/// other kinds left out), the index in `truth.presses` it is matched to, if any.
///
/// A press is matched to a true press whose contact lies within `window_ms` of it, each at most
/// once; pairs of the same key go first, then the closest in time (DESIGN.md §4).
///
/// ```
/// use stereotype_typing::score::{Truth, TruthPress, match_presses};
/// use stereotype_typing::{EventKind, KeyEvent};
/// let truth = Truth {
///     fps: 60.0,
///     text: "a".into(),
///     presses: vec![TruthPress {
///         code: "KeyA".into(),
///         finger: "L5".into(),
///         contact_ms: 100.0,
///         release_ms: 200.0,
///         contact_frame: 6,
///     }],
/// };
/// let press = |t_ms: f64| KeyEvent {
///     t_ms,
///     frame: 0,
///     kind: EventKind::Press,
///     code: "KeyA".into(),
///     label: "a".into(),
///     finger: "L5".into(),
///     pos_mm: [0.0; 2],
///     height_mm: 0.0,
///     confidence: 1.0,
/// };
/// assert_eq!(match_presses(&[press(150.0), press(400.0)], &truth, 80.0), [Some(0), None]);
/// ```
#[must_use]
pub fn match_presses(events: &[KeyEvent], truth: &Truth, window_ms: f64) -> Vec<Option<usize>> {
    let preds: Vec<&KeyEvent> = events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .collect();
    let mut pairs: Vec<(bool, f64, usize, usize)> = Vec::new();
    for (i, p) in preds.iter().enumerate() {
        for (j, t) in truth.presses.iter().enumerate() {
            let dt = (p.t_ms - t.contact_ms).abs();
            if dt <= window_ms {
                pairs.push((p.code != t.code, dt, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut of_pred = vec![None; preds.len()];
    let mut used_t = vec![false; truth.presses.len()];
    for (_, _, i, j) in pairs {
        if of_pred[i].is_some() || used_t[j] {
            continue;
        }
        of_pred[i] = Some(j);
        used_t[j] = true;
    }
    of_pred
}

/// Scores the events and text of one run against its truth.
#[must_use]
pub fn score(events: &[KeyEvent], text: &str, truth: &Truth, window_ms: f64) -> TypingScore {
    let preds: Vec<&KeyEvent> = events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .collect();
    let (mut matched, mut right_key) = (0usize, 0usize);
    let mut latency = Vec::new();
    for (p, j) in preds.iter().zip(match_presses(events, truth, window_ms)) {
        let Some(j) = j else { continue };
        let t = &truth.presses[j];
        matched += 1;
        right_key += usize::from(p.code == t.code);
        latency.push(p.frame as f64 - t.contact_frame as f64);
    }
    latency.sort_by(f64::total_cmp);
    let ratio = |a: usize, b: usize| {
        if b == 0 {
            if a == 0 { 1.0 } else { 0.0 }
        } else {
            a as f64 / b as f64
        }
    };
    let precision = ratio(matched, preds.len());
    let recall = ratio(matched, truth.presses.len());
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    let n_true = truth.text.chars().count();
    TypingScore {
        precision,
        recall,
        f1,
        key_accuracy: ratio(right_key, matched),
        cer: if n_true == 0 {
            text.chars().count() as f64
        } else {
            levenshtein(text, &truth.text) as f64 / n_true as f64
        },
        false_per_100: 100.0 * ratio(preds.len() - matched, truth.presses.len().max(1)),
        latency_median_frames: percentile(&latency, 0.5),
        latency_p95_frames: percentile(&latency, 0.95),
        predicted: preds.len(),
        truth: truth.presses.len(),
        matched,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(code: &str, t_ms: f64, frame: usize) -> KeyEvent {
        KeyEvent {
            t_ms,
            frame,
            kind: EventKind::Press,
            code: code.into(),
            label: String::new(),
            finger: "L2".into(),
            pos_mm: [0.0; 2],
            height_mm: 0.0,
            confidence: 1.0,
        }
    }
    fn tp(code: &str, contact_ms: f64, contact_frame: usize) -> TruthPress {
        TruthPress {
            code: code.into(),
            finger: "L2".into(),
            contact_ms,
            release_ms: contact_ms + 100.0,
            contact_frame,
        }
    }

    #[test]
    fn metrics_by_hand() {
        // Truth: a b c d at 0, 200, 400, 600 ms (60 fps frames 0, 12, 24, 36).
        let truth = Truth {
            fps: 60.0,
            text: "abcd".into(),
            presses: vec![
                tp("KeyA", 0.0, 0),
                tp("KeyB", 200.0, 12),
                tp("KeyC", 400.0, 24),
                tp("KeyD", 600.0, 36),
            ],
        };
        // Predicted: a (+1 frame), b (+2), x instead of c (+1), a false z at 900 ms; d missed.
        let ev = [
            press("KeyA", 16.7, 1),
            press("KeyB", 233.0, 14),
            press("KeyX", 416.0, 25),
            press("KeyZ", 900.0, 54),
        ];
        let s = score(&ev, "abx", &truth, 80.0);
        assert_eq!((s.matched, s.predicted, s.truth), (3, 4, 4));
        assert!(
            (s.precision - 0.75).abs() < 1e-12
                && (s.recall - 0.75).abs() < 1e-12
                && (s.f1 - 0.75).abs() < 1e-12
        );
        assert!((s.key_accuracy - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.cer - 2.0 / 4.0).abs() < 1e-12); // "abx" → "abcd": one substitution, one insertion
        assert!((s.false_per_100 - 25.0).abs() < 1e-12);
        assert_eq!((s.latency_median_frames, s.latency_p95_frames), (1.0, 2.0));
    }

    #[test]
    fn a_press_outside_the_window_does_not_match() {
        let truth = Truth {
            fps: 60.0,
            text: "a".into(),
            presses: vec![tp("KeyA", 0.0, 0)],
        };
        let s = score(&[press("KeyA", 81.0, 5)], "a", &truth, 80.0);
        assert_eq!(s.matched, 0);
        assert_eq!(s.f1, 0.0);
    }

    #[test]
    fn matching_pairs_same_keys_first_and_uses_each_true_press_once() {
        let truth = Truth {
            fps: 60.0,
            text: "ab".into(),
            presses: vec![tp("KeyA", 100.0, 6), tp("KeyB", 130.0, 8)],
        };
        let mut release = press("KeyA", 105.0, 6);
        release.kind = EventKind::Release;
        // The B at 100 ms is closer to the true A but pairs with the true B (same key); the A
        // at 125 ms then takes the true A; the second A finds both used; a release is no press.
        let ev = [
            press("KeyB", 100.0, 6),
            release,
            press("KeyA", 125.0, 7),
            press("KeyA", 128.0, 8),
        ];
        assert_eq!(match_presses(&ev, &truth, 80.0), [Some(1), Some(0), None]);
        // A wrong key still matches in time when no same-key pair takes the true press.
        assert_eq!(
            match_presses(&[press("KeyX", 150.0, 9)], &truth, 30.0),
            [Some(1)]
        );
        assert_eq!(
            match_presses(&[press("KeyA", 300.0, 18)], &truth, 80.0),
            [None]
        );
    }

    #[test]
    fn levenshtein_cases() {
        assert_eq!(levenshtein("", "abc"), 3);
        assert_eq!(levenshtein("abc", ""), 3);
        assert_eq!(levenshtein("flaw", "lawn"), 2);
        assert_eq!(levenshtein("héllo", "hello"), 1);
    }
}
