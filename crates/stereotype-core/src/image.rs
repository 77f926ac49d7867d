//! Owned images and borrowed, strided views.
//!
//! Layout: rows are stored one after the other, `stride` elements apart (`stride ≥ width`); the
//! elements between `width` and `stride` are padding that no accessor exposes. A view holds the
//! slice from its first pixel to its last, so `sub` is a slice offset and costs nothing.

use rayon::prelude::*;

use crate::{CoreError, Pixel, Rect, Size};

/// Elements a strided buffer must hold for `size`: every full row but the last, plus one row.
fn needed_len(size: Size, stride: usize) -> usize {
    if size.width == 0 || size.height == 0 {
        0
    } else {
        (size.height - 1) * stride + size.width
    }
}

/// An owned image: pixels of type `P` in rows `stride` elements apart.
///
/// # Examples
/// ```
/// use stereotype_core::Image;
/// let mut img = Image::<f32>::new(3, 2);
/// img.row_mut(1)[2] = 1.5;
/// assert_eq!(img.get(2, 1), Some(&1.5));
/// assert_eq!(img.as_slice().map(|s| s.len()), Some(6));
/// ```
#[derive(Clone, PartialEq)]
pub struct Image<P: Pixel> {
    data: Vec<P>,
    width: usize,
    height: usize,
    stride: usize,
}

impl<P: Pixel> std::fmt::Debug for Image<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Image")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("stride", &self.stride)
            .field("pixel", &P::KIND)
            .finish()
    }
}

/// # Construction
impl<P: Pixel> Image<P> {
    /// A `width` × `height` image filled with `P::default()` (zero).
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, P::default())
    }

    /// A `width` × `height` image with every pixel set to `value`.
    #[must_use]
    pub fn filled(width: usize, height: usize, value: P) -> Self {
        Self {
            data: vec![value; width * height],
            width,
            height,
            stride: width,
        }
    }

    /// An image whose rows are `pad` elements longer than `width` (room for SIMD tails).
    #[must_use]
    pub fn with_row_padding(width: usize, height: usize, pad: usize) -> Self {
        let stride = width + pad;
        Self {
            data: vec![P::default(); stride * height],
            width,
            height,
            stride,
        }
    }

    /// An image with pixel `(x, y)` set to `f(x, y)`.
    #[must_use]
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> P) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self {
            data,
            width,
            height,
            stride: width,
        }
    }

    /// An image over a buffer of exactly `width · height` pixels in row-major order.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] when the buffer length is not `width · height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<P>) -> Result<Self, CoreError> {
        if data.len() != width * height {
            return Err(CoreError::BufferSize {
                got: data.len(),
                expected: width * height,
                size: Size::new(width, height),
                stride: width,
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride: width,
        })
    }

    /// The pixels in row-major order without padding, giving the buffer back.
    #[must_use]
    pub fn into_vec(self) -> Vec<P> {
        if self.stride == self.width {
            self.data
        } else {
            self.view().to_image().data
        }
    }
}

/// # Access
impl<P: Pixel> Image<P> {
    /// Columns.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }
    /// Rows.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }
    /// Elements from the start of one row to the start of the next.
    #[must_use]
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// Width and height.
    #[must_use]
    pub fn size(&self) -> Size {
        Size::new(self.width, self.height)
    }
    /// Whether the image has no pixels.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Row `y` (exactly `width` pixels). Panics if `y ≥ height`, like slice indexing.
    #[must_use]
    pub fn row(&self, y: usize) -> &[P] {
        &self.data[y * self.stride..][..self.width]
    }
    /// Row `y`, mutable. Panics if `y ≥ height`.
    pub fn row_mut(&mut self, y: usize) -> &mut [P] {
        &mut self.data[y * self.stride..][..self.width]
    }
    /// All rows, top to bottom.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[P]> + DoubleEndedIterator {
        let w = self.width;
        let stride = self.stride.max(1);
        self.data
            .chunks(stride)
            .take(self.height)
            .map(move |r| &r[..w])
    }
    /// All rows, mutable.
    pub fn rows_mut(&mut self) -> impl ExactSizeIterator<Item = &mut [P]> + DoubleEndedIterator {
        let w = self.width;
        let stride = self.stride.max(1);
        self.data
            .chunks_mut(stride)
            .take(self.height)
            .map(move |r| &mut r[..w])
    }
    /// Pixel `(x, y)`, or `None` outside the image. For tests and tools, not hot loops.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<&P> {
        (x < self.width && y < self.height).then(|| &self.data[y * self.stride + x])
    }
    /// Pixel `(x, y)`, mutable.
    pub fn get_mut(&mut self, x: usize, y: usize) -> Option<&mut P> {
        (x < self.width && y < self.height).then(|| &mut self.data[y * self.stride + x])
    }
    /// The pixels as one slice, or `None` when rows are padded.
    #[must_use]
    pub fn as_slice(&self) -> Option<&[P]> {
        (self.stride == self.width).then_some(&self.data[..])
    }
    /// The pixels as one mutable slice, or `None` when rows are padded.
    pub fn as_mut_slice(&mut self) -> Option<&mut [P]> {
        (self.stride == self.width).then_some(&mut self.data[..])
    }
    /// A borrowed view of the whole image.
    #[must_use]
    pub fn view(&self) -> ImageView<'_, P> {
        ImageView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }
    /// A mutable view of the whole image.
    pub fn view_mut(&mut self) -> ImageViewMut<'_, P> {
        ImageViewMut {
            data: &mut self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }
    /// Sets every pixel to `value`.
    pub fn fill(&mut self, value: P) {
        self.view_mut().fill(value);
    }
    /// A new image with `f` applied to every pixel.
    #[must_use]
    pub fn map<Q: Pixel>(&self, f: impl FnMut(P) -> Q) -> Image<Q> {
        self.view().map(f)
    }
    /// Bands of `rows_per_band` rows (the last may be shorter), with the first row of each.
    /// See [`ImageViewMut::par_row_bands_mut`].
    pub fn par_row_bands_mut(
        &mut self,
        rows_per_band: usize,
    ) -> impl IndexedParallelIterator<Item = (usize, ImageViewMut<'_, P>)> {
        self.view_mut().into_par_row_bands(rows_per_band)
    }
}

/// A borrowed, strided, read-only view of an image or of a region of one.
#[derive(Clone, Copy)]
pub struct ImageView<'a, P: Pixel> {
    data: &'a [P],
    width: usize,
    height: usize,
    stride: usize,
}

impl<P: Pixel> std::fmt::Debug for ImageView<'_, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImageView")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("stride", &self.stride)
            .finish()
    }
}

impl<'a, P: Pixel> ImageView<'a, P> {
    /// A view over a caller's buffer.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] if `stride < width` or the buffer is too short.
    pub fn from_slice(
        data: &'a [P],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, CoreError> {
        let size = Size::new(width, height);
        let expected = needed_len(size, stride);
        if stride < width || data.len() < expected {
            return Err(CoreError::BufferSize {
                got: data.len(),
                expected,
                size,
                stride,
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }
    /// Columns.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }
    /// Rows.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }
    /// Elements between the starts of consecutive rows.
    #[must_use]
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// Width and height.
    #[must_use]
    pub fn size(&self) -> Size {
        Size::new(self.width, self.height)
    }
    /// Row `y` (exactly `width` pixels). Panics if `y ≥ height`.
    #[must_use]
    pub fn row(&self, y: usize) -> &'a [P] {
        assert!(y < self.height, "row {y} out of range 0..{}", self.height);
        &self.data[y * self.stride..][..self.width]
    }
    /// All rows, top to bottom.
    pub fn rows(
        &self,
    ) -> impl ExactSizeIterator<Item = &'a [P]> + DoubleEndedIterator + use<'a, P> {
        let (data, w, s) = (self.data, self.width, self.stride);
        (0..self.height).map(move |y| &data[y * s..][..w])
    }
    /// Pixel `(x, y)`, or `None` outside the view.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<&'a P> {
        (x < self.width && y < self.height).then(|| &self.data[y * self.stride + x])
    }
    /// The zero-copy view of region `r` of this view.
    ///
    /// # Errors
    /// [`CoreError::RegionOutOfBounds`] if `r` does not fit in the view.
    pub fn sub(&self, r: Rect) -> Result<ImageView<'a, P>, CoreError> {
        if !r.fits_in(self.size()) {
            return Err(CoreError::RegionOutOfBounds {
                rect: r,
                size: self.size(),
            });
        }
        let start = if r.width == 0 || r.height == 0 {
            0
        } else {
            r.y * self.stride + r.x
        };
        let len = needed_len(r.size(), self.stride);
        Ok(ImageView {
            data: &self.data[start..start + len],
            width: r.width,
            height: r.height,
            stride: self.stride,
        })
    }
    /// A packed copy (stride = width).
    #[must_use]
    pub fn to_image(&self) -> Image<P> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in self.rows() {
            data.extend_from_slice(row);
        }
        Image {
            data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }
    /// A new image with `f` applied to every pixel.
    #[must_use]
    pub fn map<Q: Pixel>(&self, mut f: impl FnMut(P) -> Q) -> Image<Q> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in self.rows() {
            data.extend(row.iter().map(|&p| f(p)));
        }
        Image {
            data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }
}

/// A borrowed, strided, mutable view of an image or of a region of one.
pub struct ImageViewMut<'a, P: Pixel> {
    data: &'a mut [P],
    width: usize,
    height: usize,
    stride: usize,
}

impl<P: Pixel> std::fmt::Debug for ImageViewMut<'_, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImageViewMut")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("stride", &self.stride)
            .finish()
    }
}

impl<'a, P: Pixel> ImageViewMut<'a, P> {
    /// A mutable view over a caller's buffer.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] if `stride < width` or the buffer is too short.
    pub fn from_slice(
        data: &'a mut [P],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, CoreError> {
        let size = Size::new(width, height);
        let expected = needed_len(size, stride);
        if stride < width || data.len() < expected {
            return Err(CoreError::BufferSize {
                got: data.len(),
                expected,
                size,
                stride,
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }
    /// Columns.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }
    /// Rows.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }
    /// Elements between the starts of consecutive rows.
    #[must_use]
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// Width and height.
    #[must_use]
    pub fn size(&self) -> Size {
        Size::new(self.width, self.height)
    }
    /// Row `y`. Panics if `y ≥ height`.
    #[must_use]
    pub fn row(&self, y: usize) -> &[P] {
        assert!(y < self.height, "row {y} out of range 0..{}", self.height);
        &self.data[y * self.stride..][..self.width]
    }
    /// Row `y`, mutable. Panics if `y ≥ height`.
    pub fn row_mut(&mut self, y: usize) -> &mut [P] {
        assert!(y < self.height, "row {y} out of range 0..{}", self.height);
        &mut self.data[y * self.stride..][..self.width]
    }
    /// All rows, mutable, top to bottom.
    pub fn rows_mut(&mut self) -> impl Iterator<Item = &mut [P]> {
        let (w, h) = (self.width, self.height);
        self.data
            .chunks_mut(self.stride.max(1))
            .take(h)
            .map(move |r| &mut r[..w])
    }
    /// Pixel `(x, y)`, or `None` outside the view.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<&P> {
        (x < self.width && y < self.height).then(|| &self.data[y * self.stride + x])
    }
    /// Pixel `(x, y)`, mutable.
    pub fn get_mut(&mut self, x: usize, y: usize) -> Option<&mut P> {
        (x < self.width && y < self.height).then(|| &mut self.data[y * self.stride + x])
    }
    /// A read-only view of the same pixels.
    #[must_use]
    pub fn as_view(&self) -> ImageView<'_, P> {
        ImageView {
            data: self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }
    /// A shorter-lived mutable view of the same pixels.
    pub fn reborrow(&mut self) -> ImageViewMut<'_, P> {
        ImageViewMut {
            data: self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }
    /// The mutable view of region `r`.
    ///
    /// # Errors
    /// [`CoreError::RegionOutOfBounds`] if `r` does not fit in the view.
    pub fn sub_mut(&mut self, r: Rect) -> Result<ImageViewMut<'_, P>, CoreError> {
        if !r.fits_in(self.size()) {
            return Err(CoreError::RegionOutOfBounds {
                rect: r,
                size: self.size(),
            });
        }
        let start = if r.width == 0 || r.height == 0 {
            0
        } else {
            r.y * self.stride + r.x
        };
        let len = needed_len(r.size(), self.stride);
        Ok(ImageViewMut {
            data: &mut self.data[start..start + len],
            width: r.width,
            height: r.height,
            stride: self.stride,
        })
    }
    /// Sets every pixel to `value`.
    pub fn fill(&mut self, value: P) {
        for row in self.rows_mut() {
            row.fill(value);
        }
    }
    /// Copies `src` into this view.
    ///
    /// # Errors
    /// [`CoreError::SizeMismatch`] when the sizes differ.
    pub fn copy_from(&mut self, src: &ImageView<'_, P>) -> Result<(), CoreError> {
        if src.size() != self.size() {
            return Err(CoreError::SizeMismatch {
                what: "copy_from",
                a: self.size(),
                b: src.size(),
            });
        }
        for (y, dst) in self.rows_mut().enumerate() {
            dst.copy_from_slice(src.row(y));
        }
        Ok(())
    }
    /// Splits the view into bands of `rows_per_band` rows (the last may be shorter) for rayon,
    /// each with the index of its first row. Fixed band boundaries make results independent of
    /// the thread count (STYLE.md §3.6). `rows_per_band = 0` is treated as 1.
    pub fn into_par_row_bands(
        self,
        rows_per_band: usize,
    ) -> impl IndexedParallelIterator<Item = (usize, ImageViewMut<'a, P>)> {
        let rows = rows_per_band.max(1);
        let (w, h, s) = (self.width, self.height, self.stride);
        let len = needed_len(self.size(), s);
        let chunk = (rows * s).max(1);
        self.data[..len]
            .par_chunks_mut(chunk)
            .enumerate()
            .map(move |(i, data)| {
                let y0 = i * rows;
                let bh = rows.min(h - y0);
                (
                    y0,
                    ImageViewMut {
                        data,
                        width: w,
                        height: bh,
                        stride: s,
                    },
                )
            })
    }
    /// [`Self::into_par_row_bands`] on a reborrow.
    pub fn par_row_bands_mut(
        &mut self,
        rows_per_band: usize,
    ) -> impl IndexedParallelIterator<Item = (usize, ImageViewMut<'_, P>)> {
        self.reborrow().into_par_row_bands(rows_per_band)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_rows_hide_padding() {
        let mut img = Image::<u8>::with_row_padding(3, 2, 5);
        assert_eq!(img.stride(), 8);
        assert!(img.as_slice().is_none());
        img.row_mut(1).copy_from_slice(&[1, 2, 3]);
        assert_eq!(
            img.rows().collect::<Vec<_>>(),
            vec![&[0, 0, 0][..], &[1, 2, 3][..]]
        );
        assert_eq!(img.into_vec(), vec![0, 0, 0, 1, 2, 3]);
    }

    #[test]
    fn sub_out_of_bounds_is_an_error() {
        let img = Image::<u8>::new(4, 4);
        assert!(matches!(
            img.view().sub(Rect::new(3, 0, 2, 1)),
            Err(CoreError::RegionOutOfBounds { .. })
        ));
        assert!(img.view().sub(Rect::new(usize::MAX, 0, 2, 1)).is_err());
        assert_eq!(
            img.view().sub(Rect::new(4, 4, 0, 0)).map(|v| v.size()).ok(),
            Some(Size::new(0, 0))
        );
    }

    #[test]
    fn bands_cover_every_row_once() {
        let mut img = Image::<u16>::with_row_padding(5, 11, 3);
        img.par_row_bands_mut(4).for_each(|(y0, mut band)| {
            for (dy, row) in band.rows_mut().enumerate() {
                row.fill((y0 + dy) as u16 + 1);
            }
        });
        for y in 0..11 {
            assert!(img.row(y).iter().all(|&v| v == y as u16 + 1));
        }
    }

    #[test]
    fn from_slice_checks_length() {
        let data = vec![0u8; 10];
        assert!(ImageView::from_slice(&data, 4, 3, 3).is_err()); // stride < width
        assert!(ImageView::from_slice(&data, 4, 3, 4).is_err()); // needs 12
        assert!(ImageView::from_slice(&data, 2, 3, 4).is_ok()); // needs 10
    }
}
