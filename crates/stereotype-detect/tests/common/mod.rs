//! Shared helpers of the model tests: where the MediaPipe model files are.

use std::path::PathBuf;

/// The models folder when every model file is there; `Ok(None)` (after one printed line) when
/// it is not and `STEREOTYPE_REQUIRE_DATA` is not `1`; an error with the fetch instruction
/// otherwise ([`stereotype_testkit::prerequisite`]).
pub fn models_dir() -> Result<Option<PathBuf>, String> {
    let dir = stereotype_detect::hands::models::default_dir();
    let what = format!(
        "the hand models in {} (run scripts/fetch-models.sh, or set STEREOTYPE_MODELS)",
        dir.display()
    );
    let present = stereotype_detect::hands::models::missing(&dir).is_empty();
    match stereotype_testkit::prerequisite(present, &what) {
        Ok(true) => Ok(Some(dir)),
        Ok(false) => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}
