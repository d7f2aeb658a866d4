//! Owned images and borrowed, strided views.
//!
//! * [`Image<T>`] owns a tightly packed `width × height` buffer (stride = width).
//! * [`ImageView<'a, T>`] borrows any buffer with a row stride ≥ width (a crop of a larger image, a row-padded
//!   camera frame). It is `Copy`, so kernels take it by value.
//! * [`ImageViewMut<'a, T>`] is the mutable counterpart.
//!
//! Constructors from slices check the geometry and return an error instead of panicking. Strides are in elements,
//! not bytes. Images may be empty (0 × N); kernels refuse empty input with [`Error::EmptyImage`].

use crate::error::{Error, Result};

mod sealed {
    pub trait Sealed {}
}

/// The element depth of a pixel type, as OpenCV's `CV_8U`, `CV_16U`...
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// `u8` (`CV_8U`).
    U8,
    /// `u16` (`CV_16U`).
    U16,
    /// `i16` (`CV_16S`).
    I16,
    /// `f32` (`CV_32F`).
    F32,
    /// `f64` (`CV_64F`).
    F64,
}

/// A single-channel pixel type the kernels understand: `u8`, `u16`, `i16`, `f32`, `f64`.
pub trait Pixel: sealed::Sealed + Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + 'static {
    /// The depth tag.
    const DEPTH: Depth;
    /// The value as `f64` (exact for every supported type).
    fn to_f64(self) -> f64;
    /// The value as `f32` (exact for the integer types).
    fn to_f32(self) -> f32;
}

macro_rules! pixel {
    ($t:ty, $d:ident) => {
        impl sealed::Sealed for $t {}
        impl Pixel for $t {
            const DEPTH: Depth = Depth::$d;
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn to_f32(self) -> f32 {
                self as f32
            }
        }
    };
}
pixel!(u8, U8);
pixel!(u16, U16);
pixel!(i16, I16);
pixel!(f32, F32);
pixel!(f64, F64);

fn check_geometry(len: usize, width: usize, height: usize, stride: usize) -> Result<()> {
    if stride < width {
        return Err(Error::StrideTooSmall { stride, width });
    }
    let needed = if height == 0 || width == 0 {
        0
    } else {
        stride.checked_mul(height - 1).and_then(|n| n.checked_add(width)).ok_or(Error::BufferTooSmall {
            len,
            width,
            height,
            stride,
            needed: usize::MAX,
        })?
    };
    if len < needed {
        return Err(Error::BufferTooSmall { len, width, height, stride, needed });
    }
    Ok(())
}

/// An owned, tightly packed single-channel image.
///
/// ```
/// use peregrine_kernels::Image;
/// let mut img = Image::<u8>::new(4, 3);
/// img.row_mut(1)[2] = 9;
/// assert_eq!(img.get(2, 1), Some(9));
/// assert_eq!(img.view().row(1), &[0, 0, 9, 0]);
/// ```
#[derive(Clone, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

impl<T: std::fmt::Debug> std::fmt::Debug for Image<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Image<{}>({}×{})", std::any::type_name::<T>(), self.width, self.height)
    }
}

impl<T: Pixel> Image<T> {
    /// A zero-filled image.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, T::default())
    }

    /// An image with every pixel set to `value`.
    #[must_use]
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Image { width, height, data: vec![value; width * height] }
    }

    /// Wraps a packed buffer of exactly `width * height` elements.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        if data.len() != width * height {
            return Err(Error::BufferTooSmall {
                len: data.len(),
                width,
                height,
                stride: width,
                needed: width * height,
            });
        }
        Ok(Image { width, height, data })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    #[must_use]
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Image { width, height, data }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }
    /// The packed pixels, row-major.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }
    /// The packed pixels, row-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }
    /// Gives up the buffer.
    #[must_use]
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
    /// Row `y` (panics if `y >= height`, like slice indexing).
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }
    /// Row `y`, mutable.
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }
    /// Pixel `(x, y)`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }
    /// A borrowed view of the whole image.
    pub fn view(&self) -> ImageView<'_, T> {
        ImageView { data: &self.data, width: self.width, height: self.height, stride: self.width }
    }
    /// A mutable view of the whole image.
    pub fn view_mut(&mut self) -> ImageViewMut<'_, T> {
        ImageViewMut { data: &mut self.data, width: self.width, height: self.height, stride: self.width }
    }
    /// Applies `f` to every pixel, giving a new image.
    #[must_use]
    pub fn map<U: Pixel>(&self, f: impl Fn(T) -> U) -> Image<U> {
        Image { width: self.width, height: self.height, data: self.data.iter().map(|&v| f(v)).collect() }
    }
}

/// A borrowed, strided, read-only single-channel image.
#[derive(Clone, Copy)]
pub struct ImageView<'a, T> {
    data: &'a [T],
    width: usize,
    height: usize,
    stride: usize,
}

impl<T> std::fmt::Debug for ImageView<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ImageView({}×{}, stride {})", self.width, self.height, self.stride)
    }
}

impl<'a, T: Pixel> ImageView<'a, T> {
    /// A view of `data` with the given geometry; `stride` is in elements.
    ///
    /// ```
    /// use peregrine_kernels::ImageView;
    /// let buf = [1u8, 2, 3, 0, 4, 5, 6, 0];
    /// let v = ImageView::new(&buf, 3, 2, 4).unwrap();
    /// assert_eq!(v.row(1), &[4, 5, 6]);
    /// assert!(ImageView::new(&buf, 5, 2, 4).is_err()); // stride < width
    /// ```
    pub fn new(data: &'a [T], width: usize, height: usize, stride: usize) -> Result<Self> {
        check_geometry(data.len(), width, height, stride)?;
        Ok(ImageView { data, width, height, stride })
    }

    /// A packed view (stride = width).
    pub fn from_slice(data: &'a [T], width: usize, height: usize) -> Result<Self> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Row stride in elements.
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
    /// True when the view has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }
    /// The whole buffer the view reads (row `y` starts at `y · stride`).
    #[inline]
    pub(crate) fn data(&self) -> &'a [T] {
        self.data
    }
    /// Row `y`, `width` elements (panics if `y >= height`).
    #[inline]
    pub fn row(&self, y: usize) -> &'a [T] {
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }
    /// Pixel `(x, y)`, or `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        (x < self.width && y < self.height).then(|| self.data[y * self.stride + x])
    }
    /// Iterator over the rows.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &'a [T]> + '_ {
        (0..self.height).map(move |y| self.row(y))
    }
    /// The rectangle `[x, x + width) × [y, y + height)` of this view.
    pub fn crop(&self, x: usize, y: usize, width: usize, height: usize) -> Result<Self> {
        if x.checked_add(width).is_none_or(|e| e > self.width) || y.checked_add(height).is_none_or(|e| e > self.height)
        {
            return Err(Error::SizeMismatch {
                what: "crop rectangle exceeds the view",
                expected: (self.width, self.height),
                got: (x.saturating_add(width), y.saturating_add(height)),
            });
        }
        if width == 0 || height == 0 {
            return Ok(ImageView { data: &[], width, height, stride: width });
        }
        let start = y * self.stride + x;
        Ok(ImageView { data: &self.data[start..], width, height, stride: self.stride })
    }
    /// Copies into a packed owned image.
    #[must_use]
    pub fn to_image(&self) -> Image<T> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for r in self.rows() {
            data.extend_from_slice(r);
        }
        Image { width: self.width, height: self.height, data }
    }
    /// Errors with [`Error::EmptyImage`] if the view has no pixels.
    pub fn require_non_empty(&self, what: &'static str) -> Result<()> {
        if self.is_empty() { Err(Error::EmptyImage { what, width: self.width, height: self.height }) } else { Ok(()) }
    }
}

/// A borrowed, strided, mutable single-channel image.
pub struct ImageViewMut<'a, T> {
    data: &'a mut [T],
    width: usize,
    height: usize,
    stride: usize,
}

impl<T> std::fmt::Debug for ImageViewMut<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ImageViewMut({}×{}, stride {})", self.width, self.height, self.stride)
    }
}

impl<'a, T: Pixel> ImageViewMut<'a, T> {
    /// A mutable view of `data`; `stride` is in elements.
    pub fn new(data: &'a mut [T], width: usize, height: usize, stride: usize) -> Result<Self> {
        check_geometry(data.len(), width, height, stride)?;
        Ok(ImageViewMut { data, width, height, stride })
    }
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Row stride in elements.
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
    /// Row `y`, read-only.
    pub fn row(&self, y: usize) -> &[T] {
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }
    /// Row `y`, mutable.
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        let start = y * self.stride;
        &mut self.data[start..start + self.width]
    }
    /// A read-only view of the same pixels.
    pub fn as_view(&self) -> ImageView<'_, T> {
        ImageView { data: self.data, width: self.width, height: self.height, stride: self.stride }
    }
    /// Copies `src` into this view; the sizes must agree.
    pub fn copy_from(&mut self, src: ImageView<'_, T>) -> Result<()> {
        if src.size() != self.size() {
            return Err(Error::SizeMismatch { what: "copy_from", expected: self.size(), got: src.size() });
        }
        for y in 0..self.height {
            self.row_mut(y).copy_from_slice(src.row(y));
        }
        Ok(())
    }
}

impl<'a, T: Pixel> From<&'a Image<T>> for ImageView<'a, T> {
    fn from(img: &'a Image<T>) -> Self {
        img.view()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_is_checked() {
        let buf = vec![0u8; 10];
        assert!(ImageView::new(&buf, 4, 3, 3).is_err());
        assert!(ImageView::new(&buf, 4, 3, 4).is_err()); // needs 12
        assert!(ImageView::new(&buf, 4, 2, 6).is_ok()); // needs 10
        assert!(ImageView::new(&buf, 0, 0, 0).is_ok());
        assert!(ImageView::new(&buf, 3, usize::MAX, usize::MAX).is_err());
        assert!(Image::from_vec(3, 3, vec![0u8; 8]).is_err());
    }

    #[test]
    fn crop_shares_stride() {
        let img = Image::from_fn(5, 4, |x, y| (10 * y + x) as u8);
        let c = img.view().crop(1, 2, 3, 2).unwrap();
        assert_eq!(c.row(0), &[21, 22, 23]);
        assert_eq!(c.row(1), &[31, 32, 33]);
        assert_eq!(c.stride(), 5);
        assert!(img.view().crop(3, 0, 3, 1).is_err());
        assert_eq!(c.to_image().as_slice(), &[21, 22, 23, 31, 32, 33]);
    }
}
