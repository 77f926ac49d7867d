//! The built-in layouts, written as rows of keys in key units like a KLE file.

use crate::{Key, Layout, RectMm, UNIT_MM};

/// The names [`Layout::builtin`] knows (`flat` is an alias of `printable`).
pub const BUILTIN_NAMES: &[&str] = &[
    "ansi-104",
    "ansi-tkl",
    "iso-105",
    "numpad",
    "printable",
    "flat",
];

/// One item of a row: a key of `w` units (`h` rows tall), or a gap.
enum It {
    K(&'static str, f64),
    T(&'static str, f64, f64),
    G(f64),
}
use It::{G, K, T};

/// Lays out rows starting at unit offset `(u0, v0)`; each row is `(v in units, items)`.
fn place(keys: &mut Vec<Key>, u0: f64, rows: &[(f64, Vec<It>)]) {
    for (v, items) in rows {
        let mut u = u0;
        for it in items {
            match *it {
                G(w) => u += w,
                K(code, w) | T(code, w, _) => {
                    let h = if let T(_, _, h) = *it { h } else { 1.0 };
                    keys.push(Key::new(
                        code,
                        RectMm {
                            u: u * UNIT_MM,
                            v: v * UNIT_MM,
                            w: w * UNIT_MM,
                            h: h * UNIT_MM,
                        },
                    ));
                    u += w;
                }
            }
        }
    }
}

/// A run of 1u keys from space-separated codes.
fn letters(s: &'static str) -> Vec<It> {
    s.split(' ').map(|c| K(c, 1.0)).collect()
}

fn function_row() -> (f64, Vec<It>) {
    let mut r = vec![K("Escape", 1.0), G(1.0)];
    r.extend(letters("F1 F2 F3 F4"));
    r.push(G(0.5));
    r.extend(letters("F5 F6 F7 F8"));
    r.push(G(0.5));
    r.extend(letters("F9 F10 F11 F12"));
    (0.0, r)
}

/// The ANSI alphanumeric block (rows 1–5 of a full keyboard) starting at row `v0`.
fn ansi_main(v0: f64) -> Vec<(f64, Vec<It>)> {
    let mut r1 = letters(
        "Backquote Digit1 Digit2 Digit3 Digit4 Digit5 Digit6 Digit7 Digit8 Digit9 Digit0 Minus Equal",
    );
    r1.push(K("Backspace", 2.0));
    let mut r2 = vec![K("Tab", 1.5)];
    r2.extend(letters(
        "KeyQ KeyW KeyE KeyR KeyT KeyY KeyU KeyI KeyO KeyP BracketLeft BracketRight",
    ));
    r2.push(K("Backslash", 1.5));
    let mut r3 = vec![K("CapsLock", 1.75)];
    r3.extend(letters(
        "KeyA KeyS KeyD KeyF KeyG KeyH KeyJ KeyK KeyL Semicolon Quote",
    ));
    r3.push(K("Enter", 2.25));
    let mut r4 = vec![K("ShiftLeft", 2.25)];
    r4.extend(letters(
        "KeyZ KeyX KeyC KeyV KeyB KeyN KeyM Comma Period Slash",
    ));
    r4.push(K("ShiftRight", 2.75));
    let r5 = bottom_row();
    vec![
        (v0, r1),
        (v0 + 1.0, r2),
        (v0 + 2.0, r3),
        (v0 + 3.0, r4),
        (v0 + 4.0, r5),
    ]
}

fn bottom_row() -> Vec<It> {
    vec![
        K("ControlLeft", 1.25),
        K("MetaLeft", 1.25),
        K("AltLeft", 1.25),
        K("Space", 6.25),
        K("AltRight", 1.25),
        K("MetaRight", 1.25),
        K("ContextMenu", 1.25),
        K("ControlRight", 1.25),
    ]
}

/// The ISO block: Enter spans two rows, `Backslash` sits beside it, `IntlBackslash` by the short
/// left Shift.
fn iso_main(keys: &mut Vec<Key>, v0: f64) {
    let mut r1 = letters(
        "Backquote Digit1 Digit2 Digit3 Digit4 Digit5 Digit6 Digit7 Digit8 Digit9 Digit0 Minus Equal",
    );
    r1.push(K("Backspace", 2.0));
    let mut r2 = vec![K("Tab", 1.5)];
    r2.extend(letters(
        "KeyQ KeyW KeyE KeyR KeyT KeyY KeyU KeyI KeyO KeyP BracketLeft BracketRight",
    ));
    let mut r3 = vec![K("CapsLock", 1.75)];
    r3.extend(letters(
        "KeyA KeyS KeyD KeyF KeyG KeyH KeyJ KeyK KeyL Semicolon Quote Backslash",
    ));
    let mut r4 = vec![K("ShiftLeft", 1.25), K("IntlBackslash", 1.0)];
    r4.extend(letters(
        "KeyZ KeyX KeyC KeyV KeyB KeyN KeyM Comma Period Slash",
    ));
    r4.push(K("ShiftRight", 2.75));
    place(
        keys,
        0.0,
        &[
            (v0, r1),
            (v0 + 1.0, r2),
            (v0 + 2.0, r3),
            (v0 + 3.0, r4),
            (v0 + 4.0, bottom_row()),
        ],
    );
    // ISO Enter: 1.25u wide over two rows, with a 1.5u wide upper part.
    let mut enter = Key::new(
        "Enter",
        RectMm {
            u: 13.75 * UNIT_MM,
            v: (v0 + 1.0) * UNIT_MM,
            w: 1.25 * UNIT_MM,
            h: 2.0 * UNIT_MM,
        },
    );
    enter.rect2 = Some(RectMm {
        u: 13.5 * UNIT_MM,
        v: (v0 + 1.0) * UNIT_MM,
        w: 0.25 * UNIT_MM,
        h: UNIT_MM,
    });
    // Keep layout order: insert Enter after BracketRight.
    let at = keys
        .iter()
        .position(|k| k.code == "BracketRight")
        .map_or(keys.len(), |i| i + 1);
    keys.insert(at, enter);
}

/// The navigation block and arrows to the right of the main block (TKL), `u0` = 15.25u.
fn nav(keys: &mut Vec<Key>, v0: f64) {
    let u0 = 15.25;
    place(
        keys,
        u0,
        &[
            (0.0, letters("PrintScreen ScrollLock Pause")),
            (v0, letters("Insert Home PageUp")),
            (v0 + 1.0, letters("Delete End PageDown")),
            (v0 + 3.0, vec![G(1.0), K("ArrowUp", 1.0)]),
            (v0 + 4.0, letters("ArrowLeft ArrowDown ArrowRight")),
        ],
    );
}

fn numpad(keys: &mut Vec<Key>, u0: f64, v0: f64) {
    place(
        keys,
        u0,
        &[
            (
                v0,
                letters("NumLock NumpadDivide NumpadMultiply NumpadSubtract"),
            ),
            (
                v0 + 1.0,
                vec![
                    K("Numpad7", 1.0),
                    K("Numpad8", 1.0),
                    K("Numpad9", 1.0),
                    T("NumpadAdd", 1.0, 2.0),
                ],
            ),
            (v0 + 2.0, letters("Numpad4 Numpad5 Numpad6")),
            (
                v0 + 3.0,
                vec![
                    K("Numpad1", 1.0),
                    K("Numpad2", 1.0),
                    K("Numpad3", 1.0),
                    T("NumpadEnter", 1.0, 2.0),
                ],
            ),
            (v0 + 4.0, vec![K("Numpad0", 2.0), K("NumpadDecimal", 1.0)]),
        ],
    );
}

/// Sorts keys into reading order (rows by top edge, then left to right).
fn reading_order(keys: &mut [Key]) {
    keys.sort_by(|a, b| {
        let ra = (a.rect.v / UNIT_MM * 4.0).round() as i64;
        let rb = (b.rect.v / UNIT_MM * 4.0).round() as i64;
        ra.cmp(&rb).then(a.rect.u.total_cmp(&b.rect.u))
    });
}

pub(crate) fn build(name: &str) -> Option<Layout> {
    let mut keys = Vec::new();
    // The main block starts 1.5u down: the function row and a half-unit gap.
    let v0 = 1.5;
    match name {
        "ansi-104" => {
            place(&mut keys, 0.0, &[function_row()]);
            place(&mut keys, 0.0, &ansi_main(v0));
            nav(&mut keys, v0);
            numpad(&mut keys, 18.5, v0);
        }
        "ansi-tkl" => {
            place(&mut keys, 0.0, &[function_row()]);
            place(&mut keys, 0.0, &ansi_main(v0));
            nav(&mut keys, v0);
        }
        "iso-105" => {
            place(&mut keys, 0.0, &[function_row()]);
            iso_main(&mut keys, v0);
            nav(&mut keys, v0);
            numpad(&mut keys, 18.5, v0);
        }
        "numpad" => numpad(&mut keys, 0.0, 0.0),
        // A 60 % ANSI block: no function row, no navigation keys; prints on A4 landscape.
        "printable" | "flat" => place(&mut keys, 0.0, &ansi_main(0.0)),
        _ => return None,
    }
    reading_order(&mut keys);
    Some(Layout::from_keys(name, keys))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Key counts are the standard ones (104 ANSI, 87 TKL, 105 ISO, 17 keypad, 61 for 60 %), rows
    /// are 15u wide, and no two keys overlap.
    #[test]
    fn built_ins_have_standard_counts_and_no_overlap() {
        for (name, n) in [
            ("ansi-104", 104),
            ("ansi-tkl", 87),
            ("iso-105", 105),
            ("numpad", 17),
            ("printable", 61),
        ] {
            let l = build(name).unwrap();
            assert_eq!(l.keys().len(), n, "{name}");
            let mut codes: Vec<_> = l.keys().iter().map(|k| k.code.clone()).collect();
            codes.sort();
            codes.dedup();
            assert_eq!(codes.len(), n, "{name}: duplicate codes");
            assert!(!codes.iter().any(|c| c == "Unidentified"), "{name}");
            for (i, a) in l.keys().iter().enumerate() {
                for b in &l.keys()[i + 1..] {
                    let (ra, rb) = (a.rect, b.rect);
                    let ov_u = (ra.u + ra.w).min(rb.u + rb.w) - ra.u.max(rb.u);
                    let ov_v = (ra.v + ra.h).min(rb.v + rb.h) - ra.v.max(rb.v);
                    assert!(
                        ov_u < 1e-6 || ov_v < 1e-6,
                        "{name}: {} overlaps {}",
                        a.code,
                        b.code
                    );
                }
            }
        }
        let l = build("ansi-104").unwrap();
        let bs = l.key("Backspace").unwrap().rect;
        assert!((bs.u + bs.w - 15.0 * UNIT_MM).abs() < 1e-9);
        let sp = l.key("ControlRight").unwrap().rect;
        assert!((sp.u + sp.w - 15.0 * UNIT_MM).abs() < 1e-9);
        let b = l.bounds();
        assert!((b.w - 22.5 * UNIT_MM).abs() < 1e-9 && (b.h - 6.5 * UNIT_MM).abs() < 1e-9);
    }

    #[test]
    fn iso_enter_covers_its_upper_part() {
        let l = build("iso-105").unwrap();
        let e = l.key("Enter").unwrap();
        assert_eq!(
            l.key_at(13.6 * UNIT_MM, 2.9 * UNIT_MM)
                .map(|k| k.code.as_str()),
            Some("Enter")
        );
        assert_eq!(
            l.key_at(13.6 * UNIT_MM, 3.9 * UNIT_MM)
                .map(|k| k.code.as_str()),
            Some("Backslash")
        );
        assert!(e.rect2.is_some());
    }
}
