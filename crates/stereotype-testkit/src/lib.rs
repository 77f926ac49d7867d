//! Test helpers for Stereotype, used only as a dev-dependency: seeded RNGs, textured synthetic
//! images and stereo pairs with known disparity, the `STEREOTYPE_DATA` resolver, golden files and
//! proptest strategies.
//!
//! # The data resolver
//! [`data_dir`] is the one way tests reach `../shared/data`:
//! - `STEREOTYPE_DATA` unset → prints one `skipped: …` line and returns `Ok(None)`, unless
//!   `STEREOTYPE_REQUIRE_DATA=1`, which makes it an error;
//! - set, but the requested path is missing → an error (never a silent skip).
//!
//! ```no_run
//! fn needs_data() -> Result<(), Box<dyn std::error::Error>> {
//!     let Some(dir) = stereotype_testkit::data_dir("stereo/kitti2015/000005_10")? else { return Ok(()) };
//!     assert!(dir.join("left.png").exists());
//!     Ok(())
//! }
//! ```
//!
//! # Golden files
//! [`golden`] keeps recorded numbers in JSON files next to the tests. `STEREOTYPE_BLESS=1`
//! rewrites them; a missing file or key fails.

use std::path::PathBuf;

use rand::{RngExt, SeedableRng};
use stereotype_core::{Image, Rgb8};

pub mod golden;
pub mod strategies;

pub use rand_chacha::ChaCha8Rng;

/// The seeded random generator every test uses (ChaCha8: fast and identical on every platform).
#[must_use]
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Why a data directory could not be resolved.
#[derive(Debug)]
pub struct DataError(pub String);

impl std::fmt::Display for DataError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for DataError {}

/// Whether `STEREOTYPE_REQUIRE_DATA=1` is set (CI): then no data test may skip.
#[must_use]
pub fn data_required() -> bool {
    std::env::var("STEREOTYPE_REQUIRE_DATA").is_ok_and(|v| v == "1")
}

/// Whether a test's prerequisite outside `$STEREOTYPE_DATA` (the hand models, say) is there,
/// by the same rules as [`data_dir`]: `Ok(true)` when `present`; otherwise an error naming
/// `what` when `STEREOTYPE_REQUIRE_DATA=1`, else one printed `skipped:` line and `Ok(false)`.
///
/// # Errors
/// `present` is false while `STEREOTYPE_REQUIRE_DATA=1`.
pub fn prerequisite(present: bool, what: &str) -> Result<bool, DataError> {
    if present {
        return Ok(true);
    }
    if data_required() {
        return Err(DataError(format!(
            "STEREOTYPE_REQUIRE_DATA=1 but {what} is missing"
        )));
    }
    println!("skipped: {what} is missing");
    Ok(false)
}

/// Resolves `relative` under `$STEREOTYPE_DATA` (see the crate docs for the rules).
///
/// # Errors
/// `STEREOTYPE_DATA` unset while `STEREOTYPE_REQUIRE_DATA=1`, or set but `relative` missing.
pub fn data_dir(relative: &str) -> Result<Option<PathBuf>, DataError> {
    let Some(root) = std::env::var_os("STEREOTYPE_DATA") else {
        if data_required() {
            return Err(DataError(format!(
                "STEREOTYPE_REQUIRE_DATA=1 but STEREOTYPE_DATA is not set (needed: {relative})"
            )));
        }
        println!("skipped: STEREOTYPE_DATA is not set (needs {relative})");
        return Ok(None);
    };
    let mut root = PathBuf::from(root);
    if root.is_relative() {
        // Cargo runs tests from the crate folder; a relative path means relative to the
        // workspace root, where `.ci/run` and people set it.
        root = workspace_root().join(root);
    }
    let path = root.join(relative);
    if !path.exists() {
        return Err(DataError(format!(
            "STEREOTYPE_DATA={} does not contain {relative} (looked for {})",
            root.display(),
            path.display()
        )));
    }
    Ok(Some(path))
}

/// The workspace root (two levels above this crate's manifest).
#[must_use]
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."))
}

/// A smooth, band-limited random texture defined at every real point: the sum of `octaves`
/// layers of bilinearly interpolated value noise. Continuous, so it can be sampled at sub-pixel
/// positions to make stereo pairs with exact disparity.
#[derive(Clone, Debug)]
pub struct Texture {
    layers: Vec<(f64, f64, Vec<f64>)>, // (cell size px, amplitude, lattice values)
    n: usize,
}

impl Texture {
    /// A texture from `seed` with features from about 2 to 32 pixels.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        let mut r = rng(seed);
        let n = 257;
        let layers = [2.0, 4.0, 8.0, 16.0, 32.0]
            .iter()
            .map(|&cell: &f64| {
                let amp = cell.sqrt();
                let vals = (0..n * n).map(|_| r.random::<f64>() * 2.0 - 1.0).collect();
                (cell, amp, vals)
            })
            .collect();
        Self { layers, n }
    }

    /// The texture value at `(x, y)`, in about `[-1, 1]`.
    #[must_use]
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        let n = self.n;
        let mut total = 0.0;
        let mut norm = 0.0;
        for (cell, amp, vals) in &self.layers {
            let (u, v) = (x / cell, y / cell);
            let (i, j) = (u.floor(), v.floor());
            let (fu, fv) = (u - i, v - j);
            let wrap = |k: f64| (k.rem_euclid(n as f64)) as usize;
            let (i0, j0, i1, j1) = (wrap(i), wrap(j), wrap(i + 1.0), wrap(j + 1.0));
            let a = vals[j0 * n + i0] * (1.0 - fu) + vals[j0 * n + i1] * fu;
            let b = vals[j1 * n + i0] * (1.0 - fu) + vals[j1 * n + i1] * fu;
            total += amp * (a * (1.0 - fv) + b * fv);
            norm += amp;
        }
        total / norm * 2.5
    }

    /// The texture mapped to 8-bit grey around 128.
    #[must_use]
    pub fn gray(&self, x: f64, y: f64) -> u8 {
        (128.0 + 100.0 * self.sample(x, y))
            .round()
            .clamp(0.0, 255.0) as u8
    }
}

/// A `width` × `height` grey image of a seeded [`Texture`].
#[must_use]
pub fn textured_gray(width: usize, height: usize, seed: u64) -> Image<u8> {
    let t = Texture::new(seed);
    Image::from_fn(width, height, |x, y| t.gray(x as f64, y as f64))
}

/// A seeded RGB image of three independent textures.
#[must_use]
pub fn textured_rgb(width: usize, height: usize, seed: u64) -> Image<Rgb8> {
    let t = [
        Texture::new(seed),
        Texture::new(seed ^ 0x9e37),
        Texture::new(seed ^ 0x79b9),
    ];
    Image::from_fn(width, height, |x, y| {
        let (x, y) = (x as f64, y as f64);
        [t[0].gray(x, y), t[1].gray(x, y), t[2].gray(x, y)]
    })
}

/// A rectified pair of a slanted plane with left-image disparity `d(x) = a + b·x` (`b < 1`), and
/// that exact disparity as ground truth. Left pixel `x` matches right pixel `x − d(x)`.
#[must_use]
pub fn slanted_pair(
    width: usize,
    height: usize,
    a: f64,
    b: f64,
    seed: u64,
) -> (Image<u8>, Image<u8>, Image<f32>) {
    let t = Texture::new(seed);
    let left = Image::from_fn(width, height, |x, y| t.gray(x as f64, y as f64));
    // Right pixel xr sees the left point xl with xl − (a + b·xl) = xr.
    let right = Image::from_fn(width, height, |x, y| {
        t.gray((x as f64 + a) / (1.0 - b), y as f64)
    });
    let gt = Image::from_fn(width, height, |x, _| (a + b * x as f64) as f32);
    (left, right, gt)
}
