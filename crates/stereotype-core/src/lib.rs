//! Images and views, pixel types, image I/O, drawing and colour maps: the base every Stereotype
//! crate stands on.
//!
//! `stereotype-core` knows nothing about cameras or stereo. It owns the buffer types that all the
//! algorithms take ([`Image`], [`ImageView`], [`ImageViewMut`]), the plain pixel types
//! ([`Pixel`]: `u8`, `u16`, `i16`, `f32`, [`Rgb8`], [`Rgb16`]), integer geometry ([`Size`],
//! [`Rect`]), file formats ([`io`]: PNG, JPEG, PGM/PPM, PFM, 16-bit disparity PNG), overlays
//! ([`draw`]) and colour maps ([`colormap`]).
//!
//! # Example
//! ```
//! use stereotype_core::{Image, Rect};
//!
//! // A 4×3 grey image whose pixel (x, y) holds 10·y + x.
//! let img = Image::<u8>::from_fn(4, 3, |x, y| (10 * y + x) as u8);
//! // A zero-copy view of the 2×2 block at (1, 1).
//! let view = img.view().sub(Rect::new(1, 1, 2, 2))?;
//! assert_eq!(view.row(0), &[11, 12]);
//! assert_eq!(view.get(1, 1), Some(&22));
//! # Ok::<(), stereotype_core::CoreError>(())
//! ```
//!
//! # Modules
//! - [`image`](crate::Image): owned images and borrowed strided views, row access, row bands for rayon.
//! - [`color`]: grey from RGB with OpenCV's fixed-point weights.
//! - [`io`]: reading and writing image and disparity files, with errors that name the file.
//! - [`draw`]: lines, circles, rectangles, polygons, 8×8 bitmap text, alpha blending.
//! - [`colormap`]: turbo, and disparity visualisation with invalid pixels in black.
//! - [`stats`]: min / max / mean / valid fraction of an image.

pub mod color;
pub mod colormap;
pub mod draw;
mod error;
mod geometry;
mod image;
pub mod io;
mod pixel;
pub mod stats;

pub use crate::error::CoreError;
pub use crate::geometry::{Rect, Size};
pub use crate::image::{Image, ImageView, ImageViewMut};
pub use crate::pixel::{Pixel, PixelKind, Rgb8, Rgb16};

/// An 8-bit grey image.
pub type GrayImage = Image<u8>;
/// An 8-bit RGB image.
pub type RgbImage = Image<Rgb8>;
/// A disparity map in pixels; `NaN` marks an invalid pixel (DESIGN.md §3).
pub type DisparityMap = Image<f32>;
