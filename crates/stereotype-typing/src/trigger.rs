//! Triggers: user rules that act on key events — a key, a chord or a typed text pattern, and
//! what to do (print a message, append the event to a file, run a command with the event on its
//! standard input). This module decides *which* rules fire; the application carries out the
//! actions (libraries never print or spawn).
//!
//! ```toml
//! [[rule]]
//! name = "save"
//! chord = ["ControlLeft", "KeyS"]
//! action = { print = "saved!" }
//!
//! [[rule]]
//! text = "brb"
//! action = { run = ["notify-send", "back soon"] }
//! ```

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::TypingError;
use crate::event::{EventKind, KeyEvent};

/// What a rule does when it fires.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Action {
    /// Print a message.
    Print(String),
    /// Append the event (JSON line) to a file.
    Append(PathBuf),
    /// Run a command (program and arguments) with the event as JSON on its stdin.
    Run(Vec<String>),
}

/// One rule: exactly one of `key`, `chord`, `text`, and an action.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// A name for messages.
    #[serde(default)]
    pub name: Option<String>,
    /// Fires when this key is pressed.
    #[serde(default)]
    pub key: Option<String>,
    /// Fires when the last key is pressed while the others are held.
    #[serde(default)]
    pub chord: Option<Vec<String>>,
    /// Fires when the typed text comes to end with this.
    #[serde(default)]
    pub text: Option<String>,
    /// What to do.
    pub action: Action,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    rule: Vec<Rule>,
}

/// A set of rules and the key state they need.
#[derive(Clone, Debug, Default)]
pub struct Triggers {
    rules: Vec<Rule>,
    held: BTreeSet<String>,
}

impl Triggers {
    /// Parses rules from TOML text; `path` is used in messages.
    ///
    /// # Errors
    /// [`TypingError::BadFile`] naming the rule and field.
    pub fn parse(text: &str, path: &Path) -> Result<Self, TypingError> {
        let bad = |field: String, expected: String| TypingError::BadFile {
            path: path.to_path_buf(),
            field,
            expected,
        };
        let f: File = toml::from_str(text).map_err(|e| bad("rule".into(), e.to_string()))?;
        for (i, r) in f.rule.iter().enumerate() {
            let n = usize::from(r.key.is_some())
                + usize::from(r.chord.is_some())
                + usize::from(r.text.is_some());
            if n != 1 {
                return Err(bad(
                    format!("rule[{i}]"),
                    format!("exactly one of key, chord, text; found {n}"),
                ));
            }
            if r.chord.as_ref().is_some_and(|c| c.len() < 2) {
                return Err(bad(
                    format!("rule[{i}].chord"),
                    "at least two key codes".into(),
                ));
            }
            if r.text.as_ref().is_some_and(String::is_empty) {
                return Err(bad(format!("rule[{i}].text"), "a non-empty pattern".into()));
            }
            if matches!(&r.action, Action::Run(cmd) if cmd.is_empty()) {
                return Err(bad(
                    format!("rule[{i}].action.run"),
                    "a program name and its arguments".into(),
                ));
            }
        }
        Ok(Self {
            rules: f.rule,
            held: BTreeSet::new(),
        })
    }

    /// Reads rules from a TOML file.
    ///
    /// # Errors
    /// I/O failure or [`TypingError::BadFile`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, TypingError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TypingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// The rules.
    #[must_use]
    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// Feeds one event and the text after it; returns the indices of the rules that fire.
    pub fn on_event(&mut self, e: &KeyEvent, text_after: &str, text_changed: bool) -> Vec<usize> {
        let mut fired = Vec::new();
        match e.kind {
            EventKind::Release => {
                self.held.remove(&e.code);
                return fired;
            }
            EventKind::Press => {}
        }
        for (i, r) in self.rules.iter().enumerate() {
            let fires = if let Some(k) = &r.key {
                *k == e.code
            } else if let Some(chord) = &r.chord {
                chord.last() == Some(&e.code)
                    && chord[..chord.len() - 1]
                        .iter()
                        .all(|c| self.held.contains(c))
            } else if let Some(t) = &r.text {
                text_changed && text_after.ends_with(t.as_str())
            } else {
                false
            };
            if fires {
                fired.push(i);
            }
        }
        self.held.insert(e.code.clone());
        fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: EventKind, code: &str) -> KeyEvent {
        KeyEvent {
            t_ms: 0.0,
            frame: 0,
            kind,
            code: code.into(),
            label: String::new(),
            finger: "L2".into(),
            pos_mm: [0.0; 2],
            height_mm: 0.0,
            confidence: 1.0,
        }
    }

    #[test]
    fn chords_keys_and_text() {
        let t = "[[rule]]\nchord = [\"ControlLeft\", \"KeyS\"]\naction = { print = \"saved\" }\n\
                 [[rule]]\nkey = \"F12\"\naction = { append = \"log.jsonl\" }\n\
                 [[rule]]\ntext = \"brb\"\naction = { run = [\"true\"] }\n";
        let mut tr = Triggers::parse(t, Path::new("t.toml")).unwrap();
        assert!(
            tr.on_event(&ev(EventKind::Press, "KeyS"), "", false)
                .is_empty()
        );
        tr.on_event(&ev(EventKind::Release, "KeyS"), "", false);
        tr.on_event(&ev(EventKind::Press, "ControlLeft"), "", false);
        assert_eq!(
            tr.on_event(&ev(EventKind::Press, "KeyS"), "", false),
            vec![0]
        );
        assert_eq!(
            tr.on_event(&ev(EventKind::Press, "F12"), "", false),
            vec![1]
        );
        assert_eq!(
            tr.on_event(&ev(EventKind::Press, "KeyB"), "ok brb", true),
            vec![2]
        );
    }

    #[test]
    fn errors_name_the_rule_and_field() {
        let e = Triggers::parse(
            "[[rule]]\nkey = \"A\"\ntext = \"x\"\naction = { print = \"x\" }\n",
            Path::new("t.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("rule[0]"), "{e}");
        let e = Triggers::parse(
            "[[rule]]\nkey = \"A\"\naction = { shout = \"x\" }\n",
            Path::new("t.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("t.toml"), "{e}");
        let e = Triggers::parse(
            "[[rule]]\nchord = [\"A\"]\naction = { print = \"x\" }\n",
            Path::new("t.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("rule[0].chord"), "{e}");
    }
}
