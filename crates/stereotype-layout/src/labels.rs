//! The legend of each W3C `KeyboardEvent.code` on a US keyboard, and the reverse look-up used by
//! the KLE and QMK importers (which carry legends, not codes).

/// `(code, label, shifted label)` for every key the built-in layouts use (US legends).
pub(crate) const LEGENDS: &[(&str, &str, Option<&str>)] = &[
    ("Escape", "Esc", None),
    ("F1", "F1", None),
    ("F2", "F2", None),
    ("F3", "F3", None),
    ("F4", "F4", None),
    ("F5", "F5", None),
    ("F6", "F6", None),
    ("F7", "F7", None),
    ("F8", "F8", None),
    ("F9", "F9", None),
    ("F10", "F10", None),
    ("F11", "F11", None),
    ("F12", "F12", None),
    ("PrintScreen", "PrtSc", None),
    ("ScrollLock", "ScrLk", None),
    ("Pause", "Pause", None),
    ("Backquote", "`", Some("~")),
    ("Digit1", "1", Some("!")),
    ("Digit2", "2", Some("@")),
    ("Digit3", "3", Some("#")),
    ("Digit4", "4", Some("$")),
    ("Digit5", "5", Some("%")),
    ("Digit6", "6", Some("^")),
    ("Digit7", "7", Some("&")),
    ("Digit8", "8", Some("*")),
    ("Digit9", "9", Some("(")),
    ("Digit0", "0", Some(")")),
    ("Minus", "-", Some("_")),
    ("Equal", "=", Some("+")),
    ("Backspace", "Backspace", None),
    ("Tab", "Tab", None),
    ("KeyQ", "q", Some("Q")),
    ("KeyW", "w", Some("W")),
    ("KeyE", "e", Some("E")),
    ("KeyR", "r", Some("R")),
    ("KeyT", "t", Some("T")),
    ("KeyY", "y", Some("Y")),
    ("KeyU", "u", Some("U")),
    ("KeyI", "i", Some("I")),
    ("KeyO", "o", Some("O")),
    ("KeyP", "p", Some("P")),
    ("BracketLeft", "[", Some("{")),
    ("BracketRight", "]", Some("}")),
    ("Backslash", "\\", Some("|")),
    ("CapsLock", "Caps", None),
    ("KeyA", "a", Some("A")),
    ("KeyS", "s", Some("S")),
    ("KeyD", "d", Some("D")),
    ("KeyF", "f", Some("F")),
    ("KeyG", "g", Some("G")),
    ("KeyH", "h", Some("H")),
    ("KeyJ", "j", Some("J")),
    ("KeyK", "k", Some("K")),
    ("KeyL", "l", Some("L")),
    ("Semicolon", ";", Some(":")),
    ("Quote", "'", Some("\"")),
    ("Enter", "Enter", None),
    ("ShiftLeft", "Shift", None),
    ("IntlBackslash", "\\", Some("|")),
    ("KeyZ", "z", Some("Z")),
    ("KeyX", "x", Some("X")),
    ("KeyC", "c", Some("C")),
    ("KeyV", "v", Some("V")),
    ("KeyB", "b", Some("B")),
    ("KeyN", "n", Some("N")),
    ("KeyM", "m", Some("M")),
    ("Comma", ",", Some("<")),
    ("Period", ".", Some(">")),
    ("Slash", "/", Some("?")),
    ("ShiftRight", "Shift", None),
    ("ControlLeft", "Ctrl", None),
    ("MetaLeft", "Win", None),
    ("AltLeft", "Alt", None),
    ("Space", "Space", None),
    ("AltRight", "Alt", None),
    ("MetaRight", "Win", None),
    ("ContextMenu", "Menu", None),
    ("ControlRight", "Ctrl", None),
    ("Insert", "Ins", None),
    ("Home", "Home", None),
    ("PageUp", "PgUp", None),
    ("Delete", "Del", None),
    ("End", "End", None),
    ("PageDown", "PgDn", None),
    ("ArrowUp", "Up", None),
    ("ArrowLeft", "Left", None),
    ("ArrowDown", "Down", None),
    ("ArrowRight", "Right", None),
    ("NumLock", "Num", None),
    ("NumpadDivide", "/", None),
    ("NumpadMultiply", "*", None),
    ("NumpadSubtract", "-", None),
    ("Numpad7", "7", None),
    ("Numpad8", "8", None),
    ("Numpad9", "9", None),
    ("NumpadAdd", "+", None),
    ("Numpad4", "4", None),
    ("Numpad5", "5", None),
    ("Numpad6", "6", None),
    ("Numpad1", "1", None),
    ("Numpad2", "2", None),
    ("Numpad3", "3", None),
    ("NumpadEnter", "Enter", None),
    ("Numpad0", "0", None),
    ("NumpadDecimal", ".", None),
];

/// The US legend of `code`: `(label, shifted)`; unknown codes label as themselves.
pub(crate) fn legend(code: &str) -> (String, Option<String>) {
    LEGENDS.iter().find(|(c, _, _)| *c == code).map_or_else(
        || (code.to_string(), None),
        |(_, l, s)| (l.to_string(), s.map(str::to_string)),
    )
}

/// Synonyms found on KLE and QMK legends, lower case, with the code they name.
const SYNONYMS: &[(&str, &str)] = &[
    ("esc", "Escape"),
    ("escape", "Escape"),
    ("bksp", "Backspace"),
    ("backspace", "Backspace"),
    ("back space", "Backspace"),
    ("bkspc", "Backspace"),
    ("tab", "Tab"),
    ("caps", "CapsLock"),
    ("caps lock", "CapsLock"),
    ("capslock", "CapsLock"),
    ("enter", "Enter"),
    ("return", "Enter"),
    ("ent", "Enter"),
    ("space", "Space"),
    ("spacebar", "Space"),
    ("spc", "Space"),
    ("win", "MetaLeft"),
    ("super", "MetaLeft"),
    ("gui", "MetaLeft"),
    ("cmd", "MetaLeft"),
    ("menu", "ContextMenu"),
    ("app", "ContextMenu"),
    ("ins", "Insert"),
    ("insert", "Insert"),
    ("del", "Delete"),
    ("delete", "Delete"),
    ("home", "Home"),
    ("end", "End"),
    ("pgup", "PageUp"),
    ("page up", "PageUp"),
    ("pgdn", "PageDown"),
    ("page down", "PageDown"),
    ("↑", "ArrowUp"),
    ("↓", "ArrowDown"),
    ("←", "ArrowLeft"),
    ("→", "ArrowRight"),
    ("up", "ArrowUp"),
    ("down", "ArrowDown"),
    ("left", "ArrowLeft"),
    ("right", "ArrowRight"),
    ("prtsc", "PrintScreen"),
    ("print screen", "PrintScreen"),
    ("scrlk", "ScrollLock"),
    ("scroll lock", "ScrollLock"),
    ("pause", "Pause"),
    ("num", "NumLock"),
    ("num lock", "NumLock"),
    ("numlock", "NumLock"),
];

/// Keys whose code has a `Left` and a `Right` twin: the first one met is the left one.
const SIDED: &[&str] = &["Shift", "Control", "Alt", "Meta"];

/// Guesses the W3C code of a key from its (possibly multi-line) KLE / QMK legend and width in
/// key units. `seen` holds the codes already given out, so that a second `Shift` becomes
/// `ShiftRight` and a second `1` on a keypad block becomes `Numpad1`.
pub(crate) fn code_from_legend(legend: &str, width_u: f64, seen: &[String]) -> Option<String> {
    let parts: Vec<String> = legend
        .split('\n')
        .map(|s| s.trim().to_lowercase())
        .filter(|s| !s.is_empty())
        .collect();
    let taken = |c: &str| seen.iter().any(|s| s == c);
    let sided = |base: &str| -> Option<String> {
        let left = format!("{base}Left");
        if taken(&left) {
            Some(format!("{base}Right"))
        } else {
            Some(left)
        }
    };
    if parts.is_empty() {
        // Only a wide blank key is taken for the space bar.
        return (width_u >= 3.0 && !taken("Space")).then(|| "Space".to_string());
    }
    for p in &parts {
        let p = p.as_str();
        match p {
            "shift" => return sided("Shift"),
            "ctrl" | "control" => return sided("Control"),
            "alt" | "opt" | "option" => return sided("Alt"),
            "win" | "super" | "gui" | "cmd" | "meta" => return sided("Meta"),
            _ => {}
        }
        if let Some((_, c)) = SYNONYMS.iter().find(|(s, _)| *s == p) {
            // A second Enter, or an Enter on a keypad-only board, is the keypad's.
            let keypad = taken("Enter") || (taken("NumLock") && !taken("KeyA"));
            if *c == "Enter" && keypad {
                return Some("NumpadEnter".to_string());
            }
            return Some((*c).to_string());
        }
    }
    // Printable legends: match any line against the unshifted or shifted label.
    for p in &parts {
        let mut found: Vec<&str> = LEGENDS
            .iter()
            .filter(|(c, l, s)| {
                !SIDED.iter().any(|b| c.starts_with(b))
                    && (l.to_lowercase() == *p || s.is_some_and(|s| s.to_lowercase() == *p))
            })
            .map(|(c, _, _)| *c)
            .collect();
        // Prefer the main block; a repeated digit or operator goes to the keypad. After a Num
        // Lock key, a one-line legend (keypads print no shifted legend) prefers the keypad.
        let keypad_first = taken("NumLock") && parts.len() == 1;
        found.sort_by_key(|c| c.starts_with("Numpad") != keypad_first);
        if let Some(c) = found.iter().find(|c| !taken(c)) {
            return Some((*c).to_string());
        }
    }
    None
}
