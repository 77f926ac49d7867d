//! Proptest strategies for images.

use proptest::prelude::*;
use stereotype_core::{Image, Pixel};

/// Images of `P` with width and height in `1..=max_side`, pixels from `pixel`.
pub fn image<P: Pixel>(
    max_side: usize,
    pixel: impl Strategy<Value = P> + Clone,
) -> impl Strategy<Value = Image<P>> {
    (1..=max_side, 1..=max_side).prop_flat_map(move |(w, h)| {
        proptest::collection::vec(pixel.clone(), w * h)
            .prop_map(move |v| Image::from_vec(w, h, v).expect("length is w·h by construction"))
    })
}
