use std::fmt;

/// An 8-bit RGB pixel, channels in R, G, B order.
pub type Rgb8 = [u8; 3];
/// A 16-bit RGB pixel, channels in R, G, B order.
pub type Rgb16 = [u16; 3];

mod sealed {
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
    impl Sealed for i16 {}
    impl Sealed for f32 {}
    impl Sealed for [u8; 3] {}
    impl Sealed for [u16; 3] {}
}

/// Which pixel type an image holds (for messages and for dynamically typed files).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PixelKind {
    /// 8-bit grey.
    Gray8,
    /// 16-bit grey.
    Gray16,
    /// Signed 16-bit (fixed-point disparity, gradients).
    I16,
    /// 32-bit float (disparity, depth).
    F32,
    /// 8-bit RGB.
    Rgb8,
    /// 16-bit RGB.
    Rgb16,
}

impl fmt::Display for PixelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PixelKind::Gray8 => "8-bit grey",
            PixelKind::Gray16 => "16-bit grey",
            PixelKind::I16 => "signed 16-bit",
            PixelKind::F32 => "32-bit float",
            PixelKind::Rgb8 => "8-bit RGB",
            PixelKind::Rgb16 => "16-bit RGB",
        })
    }
}

/// A plain pixel type: `u8`, `u16`, `i16`, `f32`, [`Rgb8`] or [`Rgb16`].
///
/// The trait is sealed: images hold only these types, so every algorithm knows their layout.
pub trait Pixel:
    Copy + Default + PartialEq + fmt::Debug + Send + Sync + 'static + sealed::Sealed
{
    /// Channels per pixel.
    const CHANNELS: usize;
    /// The runtime tag of this type.
    const KIND: PixelKind;
    /// The channel values as `f64`, for statistics and tools (not for hot loops).
    fn channels_f64(&self) -> [f64; 3];
}

impl Pixel for u8 {
    const CHANNELS: usize = 1;
    const KIND: PixelKind = PixelKind::Gray8;
    fn channels_f64(&self) -> [f64; 3] {
        [f64::from(*self); 3]
    }
}
impl Pixel for u16 {
    const CHANNELS: usize = 1;
    const KIND: PixelKind = PixelKind::Gray16;
    fn channels_f64(&self) -> [f64; 3] {
        [f64::from(*self); 3]
    }
}
impl Pixel for i16 {
    const CHANNELS: usize = 1;
    const KIND: PixelKind = PixelKind::I16;
    fn channels_f64(&self) -> [f64; 3] {
        [f64::from(*self); 3]
    }
}
impl Pixel for f32 {
    const CHANNELS: usize = 1;
    const KIND: PixelKind = PixelKind::F32;
    fn channels_f64(&self) -> [f64; 3] {
        [f64::from(*self); 3]
    }
}
impl Pixel for [u8; 3] {
    const CHANNELS: usize = 3;
    const KIND: PixelKind = PixelKind::Rgb8;
    fn channels_f64(&self) -> [f64; 3] {
        self.map(f64::from)
    }
}
impl Pixel for [u16; 3] {
    const CHANNELS: usize = 3;
    const KIND: PixelKind = PixelKind::Rgb16;
    fn channels_f64(&self) -> [f64; 3] {
        self.map(f64::from)
    }
}
