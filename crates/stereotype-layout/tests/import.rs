//! KLE and QMK import against hand-written fixtures (`tests/fixtures/README.md`), errors that
//! name the file and the field, and the `layout.json` round trip. Positions are exact: they are
//! key units × 19.05 mm, so the tolerance is floating-point rounding (1e-9 mm).

use std::path::Path;

use stereotype_layout::{Finger, Layout, LayoutError, UNIT_MM};

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

#[track_caller]
fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}

#[test]
fn kle_60_matches_the_builtin_printable_layout() {
    let kle = Layout::load(fixture("kle_60.json")).unwrap();
    let flat = Layout::builtin("printable").unwrap();
    assert_eq!(kle.keys().len(), 61);
    assert_eq!(kle.name, "kle_60");
    for k in flat.keys() {
        let got = kle
            .key(&k.code)
            .unwrap_or_else(|| panic!("{} missing", k.code));
        close(got.rect.u, k.rect.u);
        close(got.rect.v, k.rect.v);
        close(got.rect.w, k.rect.w);
        assert_eq!(got.label, k.label, "{}", k.code);
        assert_eq!(got.finger, k.finger, "{}", k.code);
    }
    // The second Shift / Ctrl / Alt / Win is the right one; the blank 6.25u key is Space.
    close(kle.key("ShiftRight").unwrap().rect.w, 2.75 * UNIT_MM);
    close(kle.key("Space").unwrap().rect.w, 6.25 * UNIT_MM);
}

#[test]
fn qmk_numpad_matches_the_builtin_keypad() {
    let q = Layout::load(fixture("qmk_numpad.json")).unwrap();
    let n = Layout::builtin("numpad").unwrap();
    assert_eq!(q.keys().len(), 17);
    for k in n.keys() {
        let got = q
            .key(&k.code)
            .unwrap_or_else(|| panic!("{} missing", k.code));
        assert_eq!(got.rect, k.rect, "{}", k.code);
    }
    assert!(q.is_numpad());
    assert_eq!(q.key("Numpad0").unwrap().finger, Finger::parse("R1"));
}

#[test]
fn errors_name_the_file_and_the_field() {
    let p = Path::new("bad.json");
    let e = Layout::parse(
        r#"{"layouts":{"LAYOUT":{"layout":[{"x":0,"y":0},{"x":"one","y":0}]}}}"#,
        "b",
        p,
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("bad.json") && msg.contains("layouts.LAYOUT.layout[1].x"),
        "{msg}"
    );
    let e = Layout::parse(r#"[["a",{"w":"wide"},"b"]]"#, "b", p).unwrap_err();
    assert!(e.to_string().contains("row 0, item 1: w"), "{e}");
    let e = Layout::parse(r#"[["a",{"r":15},"b"]]"#, "b", p).unwrap_err();
    assert!(e.to_string().contains("rotation"), "{e}");
    let e = Layout::parse("[[", "b", p).unwrap_err();
    assert!(matches!(e, LayoutError::Json { .. }), "{e}");
    let e = Layout::load("/nonexistent/x.json").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/x.json"), "{e}");
    assert!(matches!(
        Layout::resolve("no-such-layout"),
        Err(LayoutError::UnknownLayout { .. })
    ));
}

#[test]
fn layout_json_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["ansi-104", "iso-105"] {
        let l = Layout::builtin(name).unwrap();
        let p = dir.path().join(format!("{name}.json"));
        std::fs::write(&p, l.to_json()).unwrap();
        let back = Layout::load(&p).unwrap();
        assert_eq!(back.name, l.name);
        assert_eq!(back.keys().len(), l.keys().len());
        // JSON keeps 17 significant digits; serde_json's reader may differ in the last ulp.
        for (a, b) in back.keys().iter().zip(l.keys()) {
            assert_eq!(
                (&a.code, &a.label, &a.shifted, a.finger),
                (&b.code, &b.label, &b.shifted, b.finger)
            );
            for (ra, rb) in [(a.rect, b.rect)].into_iter().chain(a.rect2.zip(b.rect2)) {
                close(ra.u, rb.u);
                close(ra.v, rb.v);
                close(ra.w, rb.w);
                close(ra.h, rb.h);
            }
            assert_eq!(a.rect2.is_some(), b.rect2.is_some());
        }
    }
}

#[test]
fn text_lookup_finds_shift_and_keys() {
    let l = Layout::builtin("ansi-104").unwrap();
    let (k, s) = l.key_for_char('A').unwrap();
    assert_eq!((k.code.as_str(), s), ("KeyA", true));
    let (k, s) = l.key_for_char('7').unwrap();
    assert_eq!((k.code.as_str(), s), ("Digit7", false));
    let (k, s) = l.key_for_char('?').unwrap();
    assert_eq!((k.code.as_str(), s), ("Slash", true));
    assert_eq!(l.key_for_char(' ').unwrap().0.code, "Space");
    assert!(l.key_for_char('é').is_none());
    // The main block wins over the keypad even when it needs Shift; a keypad types its own.
    let (k, s) = l.key_for_char('+').unwrap();
    assert_eq!((k.code.as_str(), s), ("Equal", true));
    let (k, s) = l.key_for_char('*').unwrap();
    assert_eq!((k.code.as_str(), s), ("Digit8", true));
    let pad = Layout::builtin("numpad").unwrap();
    let (k, s) = pad.key_for_char('+').unwrap();
    assert_eq!((k.code.as_str(), s), ("NumpadAdd", false));
    // Point look-up: a gap between blocks is no key, and the nearest key is reported.
    let (u, v) = (15.1 * UNIT_MM, 3.0 * UNIT_MM);
    assert!(l.key_at(u, v).is_none());
    let (near, d) = l.nearest_key(u, v).unwrap();
    assert_eq!(near.code, "Backslash");
    close(d, 0.1 * UNIT_MM);
}
