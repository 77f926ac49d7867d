//! Golden numbers: recorded metrics in JSON files (`{"key": number, …}`) beside the tests.
//!
//! `STEREOTYPE_BLESS=1` writes the measured value instead of comparing. A missing file or key
//! fails (unlike OpenCV's write-if-missing), so a golden cannot pass by being absent.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

static LOCK: Mutex<()> = Mutex::new(());

/// Whether `STEREOTYPE_BLESS=1` is set.
#[must_use]
pub fn blessing() -> bool {
    std::env::var("STEREOTYPE_BLESS").is_ok_and(|v| v == "1")
}

fn load(path: &Path) -> Result<BTreeMap<String, f64>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!(
            "golden file {}: {e} (run with STEREOTYPE_BLESS=1 to create it)",
            path.display()
        )
    })?;
    serde_json::from_str(&text).map_err(|e| format!("golden file {}: {e}", path.display()))
}

fn bless(path: &Path, key: &str, value: f64) -> Result<(), String> {
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let mut map = load(path).unwrap_or_default();
    map.insert(key.to_string(), value);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    }
    let text = serde_json::to_string_pretty(&map).map_err(|e| e.to_string())?;
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
}

/// The recorded value of `key` in the golden file `path`.
///
/// # Errors
/// The file is missing or unreadable, or has no such key.
pub fn get(path: &Path, key: &str) -> Result<f64, String> {
    load(path)?.get(key).copied().ok_or_else(|| {
        format!(
            "golden file {} has no key {key:?} (bless with STEREOTYPE_BLESS=1)",
            path.display()
        )
    })
}

/// How a measured value is compared with its golden.
#[derive(Clone, Copy, Debug)]
pub enum Check {
    /// `|actual − golden| ≤ tol`.
    Close(f64),
    /// `actual ≤ golden + slack` (an error metric that must not grow).
    AtMost(f64),
    /// `actual ≥ golden − slack` (a score that must not drop).
    AtLeast(f64),
}

/// Compares `actual` with the golden `key` in `path` (or records it when blessing).
///
/// # Errors
/// A missing golden, or a comparison that fails; the message gives both numbers.
pub fn check(path: &Path, key: &str, actual: f64, how: Check) -> Result<(), String> {
    if blessing() {
        return bless(path, key, actual);
    }
    let g = get(path, key)?;
    let ok = match how {
        Check::Close(t) => (actual - g).abs() <= t,
        Check::AtMost(s) => actual <= g + s,
        Check::AtLeast(s) => actual >= g - s,
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{key}: measured {actual}, golden {g} ({how:?}) in {}",
            path.display()
        ))
    }
}
