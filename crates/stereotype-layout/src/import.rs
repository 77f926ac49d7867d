//! Import of keyboard-layout-editor (KLE) raw JSON and QMK `info.json` layouts.
//!
//! KLE raw data is an array of rows; each row is an array of legends (strings, lines separated
//! by `\n`) and property objects that apply to the next key (`x`, `y` offsets, `w`, `h`, and
//! `x2`, `y2`, `w2`, `h2` for a second rectangle); a leading object is metadata. Rotated keys
//! (`r`, `rx`, `ry`) are refused. QMK `info.json` lists absolute key positions per layout under
//! `layouts.<NAME>.layout[i]` with `x`, `y`, `w`, `h` and an optional `label`.
//!
//! Neither format carries W3C codes: the code is guessed from the legend (see
//! `labels::code_from_legend`); an unrecognised legend keeps its text as `label` and gets code
//! `Unidentified`.

use std::path::Path;

use serde_json::Value;

use crate::labels::code_from_legend;
use crate::{Key, Layout, LayoutError, RectMm, UNIT_MM, finger_for_code};

fn field_err(path: &Path, field: String, expected: &str) -> LayoutError {
    LayoutError::Field {
        path: path.to_path_buf(),
        field,
        expected: expected.to_string(),
    }
}

fn num(v: &Value, path: &Path, field: impl Fn() -> String) -> Result<f64, LayoutError> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| field_err(path, field(), "a finite number"))
}

fn make_key(legend: &str, rect: RectMm, rect2: Option<RectMm>, keys: &[Key]) -> Key {
    let seen: Vec<String> = keys.iter().map(|k| k.code.clone()).collect();
    let code = code_from_legend(legend, rect.w / UNIT_MM, &seen);
    match code {
        Some(c) => {
            let mut k = Key::new(&c, rect);
            k.rect2 = rect2;
            k
        }
        None => {
            let lines: Vec<&str> = legend
                .split('\n')
                .filter(|s| !s.trim().is_empty())
                .collect();
            // KLE puts the shifted legend first ("!\n1").
            let (label, shifted) = match lines.as_slice() {
                [s, l, ..] => ((*l).to_string(), Some((*s).to_string())),
                [l] => ((*l).to_string(), None),
                [] => (String::new(), None),
            };
            Key {
                code: "Unidentified".into(),
                label,
                shifted,
                rect,
                rect2,
                finger: finger_for_code("Unidentified"),
            }
        }
    }
}

pub(crate) fn kle(v: &Value, name: &str, path: &Path) -> Result<Layout, LayoutError> {
    let rows = v.as_array().map(Vec::as_slice).unwrap_or_default();
    let mut keys: Vec<Key> = Vec::new();
    let mut y = 0.0;
    let mut row_no = 0usize;
    for row in rows {
        let Some(items) = row.as_array() else {
            if row.is_object() && row_no == 0 && keys.is_empty() {
                continue; // metadata
            }
            return Err(field_err(path, format!("row {row_no}"), "an array of keys"));
        };
        let mut x = 0.0;
        let (mut w, mut h) = (1.0, 1.0);
        let mut second: Option<(f64, f64, f64, f64)> = None;
        for (i, it) in items.iter().enumerate() {
            let at = |p: &str| format!("row {row_no}, item {i}: {p}");
            match it {
                Value::Object(o) => {
                    for (k, val) in o {
                        let n = || num(val, path, || at(k));
                        match k.as_str() {
                            "x" => x += n()?,
                            "y" => y += n()?,
                            "w" => w = n()?,
                            "h" => h = n()?,
                            "x2" | "y2" | "w2" | "h2" => {
                                let s = second.get_or_insert((0.0, 0.0, w, h));
                                match k.as_str() {
                                    "x2" => s.0 = n()?,
                                    "y2" => s.1 = n()?,
                                    "w2" => s.2 = n()?,
                                    _ => s.3 = n()?,
                                }
                            }
                            // Only a non-zero angle rotates; rx / ry alone move its origin.
                            "r" if n()? != 0.0 => {
                                return Err(field_err(
                                    path,
                                    at(k),
                                    "no rotation (rotated keys are not supported)",
                                ));
                            }
                            _ => {} // colours, fonts, profiles: appearance only
                        }
                    }
                }
                Value::String(s) => {
                    if !(w > 0.0 && h > 0.0) {
                        return Err(field_err(path, at("w/h"), "a positive key size"));
                    }
                    let rect = RectMm {
                        u: x * UNIT_MM,
                        v: y * UNIT_MM,
                        w: w * UNIT_MM,
                        h: h * UNIT_MM,
                    };
                    let rect2 = second.take().map(|(x2, y2, w2, h2)| RectMm {
                        u: (x + x2) * UNIT_MM,
                        v: (y + y2) * UNIT_MM,
                        w: w2 * UNIT_MM,
                        h: h2 * UNIT_MM,
                    });
                    let key = make_key(s, rect, rect2, &keys);
                    keys.push(key);
                    x += w;
                    w = 1.0;
                    h = 1.0;
                }
                _ => {
                    return Err(field_err(
                        path,
                        at("key"),
                        "a legend string or a property object",
                    ));
                }
            }
        }
        y += 1.0;
        row_no += 1;
    }
    if keys.is_empty() {
        return Err(field_err(path, "(rows)".into(), "at least one key"));
    }
    Ok(Layout::from_keys(name, keys))
}

pub(crate) fn qmk(v: &Value, name: &str, path: &Path) -> Result<Layout, LayoutError> {
    let layouts = v
        .get("layouts")
        .and_then(Value::as_object)
        .ok_or_else(|| field_err(path, "layouts".into(), "an object of named layouts"))?;
    // QMK names its main layout `LAYOUT` (or LAYOUT_all / the first listed).
    let (lname, lay) = layouts
        .get_key_value("LAYOUT")
        .or_else(|| layouts.get_key_value("LAYOUT_all"))
        .or_else(|| layouts.iter().next())
        .ok_or_else(|| field_err(path, "layouts".into(), "at least one layout"))?;
    let list = lay
        .get("layout")
        .and_then(Value::as_array)
        .ok_or_else(|| field_err(path, format!("layouts.{lname}.layout"), "an array of keys"))?;
    let mut keys: Vec<Key> = Vec::new();
    for (i, k) in list.iter().enumerate() {
        let f = |p: &str| format!("layouts.{lname}.layout[{i}].{p}");
        let get = |p: &str, default: Option<f64>| -> Result<f64, LayoutError> {
            match k.get(p) {
                Some(val) => num(val, path, || f(p)),
                None => default.ok_or_else(|| field_err(path, f(p), "a number (required)")),
            }
        };
        let (x, y, w, h) = (
            get("x", None)?,
            get("y", None)?,
            get("w", Some(1.0))?,
            get("h", Some(1.0))?,
        );
        if !(w > 0.0 && h > 0.0) {
            return Err(field_err(path, f("w"), "a positive key size"));
        }
        let label = match k.get("label") {
            None => "",
            Some(Value::String(s)) => s.as_str(),
            Some(_) => return Err(field_err(path, f("label"), "a string")),
        };
        let rect = RectMm {
            u: x * UNIT_MM,
            v: y * UNIT_MM,
            w: w * UNIT_MM,
            h: h * UNIT_MM,
        };
        let key = make_key(label, rect, None, &keys);
        keys.push(key);
    }
    if keys.is_empty() {
        return Err(field_err(
            path,
            format!("layouts.{lname}.layout"),
            "at least one key",
        ));
    }
    Ok(Layout::from_keys(name, keys))
}
