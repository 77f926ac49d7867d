//! Shared helpers of the model tests: where the MediaPipe model files are.

use std::path::PathBuf;

/// The models folder when every model file is there; `Ok(None)` (after one printed line) when
/// it is not and `STEREOTYPE_REQUIRE_DATA` is not `1`; an error with the fetch instruction
/// otherwise.
pub fn models_dir() -> Result<Option<PathBuf>, String> {
    let dir = stereotype_detect::hands::models::default_dir();
    if stereotype_detect::hands::models::missing(&dir).is_empty() {
        return Ok(Some(dir));
    }
    let msg = format!(
        "hand models not found in {}: run scripts/fetch-models.sh (or set STEREOTYPE_MODELS)",
        dir.display()
    );
    if stereotype_testkit::data_required() {
        return Err(format!("STEREOTYPE_REQUIRE_DATA=1 but {msg}"));
    }
    println!("skipped: {msg}");
    Ok(None)
}
