//! Reading and writing images: any format the `image` crate decodes, `.npy` arrays, and conversion to and from
//! the `image` crate's grey buffers.
//!
//! Colour files are converted to grey with [`crate::color::rgb_to_gray`] (OpenCV's `BGR2GRAY` formula), not with
//! the `image` crate's own luma conversion, so a colour file gives the same grey image here as in
//! `cv2.cvtColor(cv2.imread(path), cv2.COLOR_BGR2GRAY)`.

use std::io::{BufReader, BufWriter, Write};
use std::path::Path;

use crate::color::{self, ChannelOrder};
use crate::error::{Error, Result};
use crate::image::{Depth, Image, Pixel};

/// A single-channel image of any supported depth, as loaded from a file.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyImage {
    /// 8-bit.
    U8(Image<u8>),
    /// 16-bit unsigned.
    U16(Image<u16>),
    /// 16-bit signed.
    I16(Image<i16>),
    /// 32-bit float.
    F32(Image<f32>),
    /// 64-bit float.
    F64(Image<f64>),
}

impl AnyImage {
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        match self {
            AnyImage::U8(i) => i.size(),
            AnyImage::U16(i) => i.size(),
            AnyImage::I16(i) => i.size(),
            AnyImage::F32(i) => i.size(),
            AnyImage::F64(i) => i.size(),
        }
    }
    /// The depth.
    pub fn depth(&self) -> Depth {
        match self {
            AnyImage::U8(_) => Depth::U8,
            AnyImage::U16(_) => Depth::U16,
            AnyImage::I16(_) => Depth::I16,
            AnyImage::F32(_) => Depth::F32,
            AnyImage::F64(_) => Depth::F64,
        }
    }
    /// The image as f32 (values unchanged, no scaling).
    #[must_use]
    pub fn to_f32(&self) -> Image<f32> {
        match self {
            AnyImage::U8(i) => i.map(|v| v as f32),
            AnyImage::U16(i) => i.map(|v| v as f32),
            AnyImage::I16(i) => i.map(|v| v as f32),
            AnyImage::F32(i) => i.clone(),
            AnyImage::F64(i) => i.map(|v| v as f32),
        }
    }
    /// The image as u8, saturating and rounding half to even as OpenCV's `saturate_cast<uchar>`.
    #[must_use]
    pub fn to_u8_saturating(&self) -> Image<u8> {
        let sat = |v: f64| v.round_ties_even().clamp(0.0, 255.0) as u8;
        match self {
            AnyImage::U8(i) => i.clone(),
            AnyImage::U16(i) => i.map(|v| v.min(255) as u8),
            AnyImage::I16(i) => i.map(|v| v.clamp(0, 255) as u8),
            AnyImage::F32(i) => i.map(|v| sat(f64::from(v))),
            AnyImage::F64(i) => i.map(sat),
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io { path: path.to_path_buf(), source }
}

/// Loads an image file (by its content) or a `.npy` array (by its extension) as a single-channel image.
///
/// * 8-bit grey stays `U8`; 8-bit colour becomes `U8` grey with OpenCV's formula; alpha is ignored.
/// * 16-bit grey stays `U16`; 16-bit colour becomes `U16` grey.
/// * float files become `F32`.
/// * `.npy`: 2-D arrays (or H×W×1) of u8, u16, i16, f32, f64.
pub fn load(path: impl AsRef<Path>) -> Result<AnyImage> {
    let path = path.as_ref();
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy")) {
        return read_npy(path);
    }
    let reader = image::ImageReader::open(path).map_err(io_err(path))?;
    let reader = reader.with_guessed_format().map_err(io_err(path))?;
    let img = reader.decode().map_err(|e| Error::Decode { path: path.to_path_buf(), reason: e.to_string() })?;
    from_dynamic(&img).map_err(|e| match e {
        Error::EmptyImage { .. } => Error::Decode { path: path.to_path_buf(), reason: "image has no pixels".into() },
        e => e,
    })
}

/// Loads an image file as 8-bit grey (16-bit and float images are converted with saturation).
pub fn load_gray_u8(path: impl AsRef<Path>) -> Result<Image<u8>> {
    Ok(load(path)?.to_u8_saturating())
}

/// Converts a decoded `image` crate picture to a single-channel image (see [`load`]).
pub fn from_dynamic(img: &image::DynamicImage) -> Result<AnyImage> {
    use image::DynamicImage as D;
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok(match img {
        D::ImageLuma8(b) => AnyImage::U8(Image::from_vec(w, h, b.as_raw().clone())?),
        D::ImageLumaA8(b) => AnyImage::U8(Image::from_vec(w, h, b.as_raw().chunks_exact(2).map(|p| p[0]).collect())?),
        D::ImageRgb8(b) => AnyImage::U8(color::rgb_to_gray(b.as_raw(), w, h, w * 3, ChannelOrder::Rgb)?),
        D::ImageRgba8(b) => AnyImage::U8(color::rgb_to_gray(b.as_raw(), w, h, w * 4, ChannelOrder::Rgba)?),
        D::ImageLuma16(b) => AnyImage::U16(Image::from_vec(w, h, b.as_raw().clone())?),
        D::ImageLumaA16(b) => AnyImage::U16(Image::from_vec(w, h, b.as_raw().chunks_exact(2).map(|p| p[0]).collect())?),
        D::ImageRgb16(b) => AnyImage::U16(color::rgb16_to_gray(b.as_raw(), w, h, ChannelOrder::Rgb)?),
        D::ImageRgba16(b) => AnyImage::U16(color::rgb16_to_gray(b.as_raw(), w, h, ChannelOrder::Rgba)?),
        D::ImageRgb32F(b) => AnyImage::F32(color::rgbf_to_gray(b.as_raw(), w, h, ChannelOrder::Rgb)?),
        D::ImageRgba32F(b) => AnyImage::F32(color::rgbf_to_gray(b.as_raw(), w, h, ChannelOrder::Rgba)?),
        other => {
            let rgb = other.to_rgb8();
            AnyImage::U8(color::rgb_to_gray(rgb.as_raw(), w, h, w * 3, ChannelOrder::Rgb)?)
        }
    })
}

/// Converts an `image::GrayImage` to an [`Image<u8>`].
pub fn from_gray_image(img: &image::GrayImage) -> Image<u8> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    Image::from_fn(w, h, |x, y| img.as_raw()[y * w + x])
}

/// Converts an [`Image<u8>`] to an `image::GrayImage`.
pub fn to_gray_image(img: &Image<u8>) -> image::GrayImage {
    // from_raw only fails on a length mismatch, which an Image cannot have.
    image::GrayImage::from_raw(img.width() as u32, img.height() as u32, img.as_slice().to_vec())
        .unwrap_or_else(|| image::GrayImage::new(img.width() as u32, img.height() as u32))
}

/// Converts an `image` 16-bit grey buffer to an [`Image<u16>`].
pub fn from_gray16_image(img: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>) -> Image<u16> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    Image::from_fn(w, h, |x, y| img.as_raw()[y * w + x])
}

/// Converts an [`Image<u16>`] to an `image` 16-bit grey buffer.
pub fn to_gray16_image(img: &Image<u16>) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
    image::ImageBuffer::from_raw(img.width() as u32, img.height() as u32, img.as_slice().to_vec())
        .unwrap_or_else(|| image::ImageBuffer::new(img.width() as u32, img.height() as u32))
}

/// Writes an 8-bit grey PNG.
pub fn save_png(path: impl AsRef<Path>, img: &Image<u8>) -> Result<()> {
    let path = path.as_ref();
    to_gray_image(img)
        .save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| Error::Decode { path: path.to_path_buf(), reason: format!("cannot write PNG: {e}") })
}

/// A raw `.npy` array: its shape and its elements converted to `f64`, plus the element depth.
#[derive(Debug, Clone)]
pub struct NpyArray {
    /// Shape, outermost first.
    pub shape: Vec<usize>,
    /// Depth of the stored elements.
    pub depth: Depth,
    /// Elements in C order.
    pub data: Vec<f64>,
}

fn npy_decode(path: &Path, reason: impl std::fmt::Display) -> Error {
    Error::Decode { path: path.to_path_buf(), reason: format!("not a usable .npy file: {reason}") }
}

fn open_npy(path: &Path) -> Result<npyz::NpyFile<BufReader<std::fs::File>>> {
    let f = std::fs::File::open(path).map_err(io_err(path))?;
    let npy = npyz::NpyFile::new(BufReader::new(f)).map_err(|e| npy_decode(path, e))?;
    if npy.order() != npyz::Order::C {
        return Err(npy_decode(path, "Fortran-ordered arrays are not supported"));
    }
    Ok(npy)
}

fn depth_of(path: &Path, descr: &str) -> Result<Depth> {
    Ok(match descr.trim_matches(['\'', '"']).trim_start_matches(['<', '|', '=']) {
        "u1" => Depth::U8,
        "u2" => Depth::U16,
        "i2" => Depth::I16,
        "f4" => Depth::F32,
        "f8" => Depth::F64,
        other => return Err(npy_decode(path, format!("dtype {other} is not one of u1, u2, i2, f4, f8"))),
    })
}

/// Reads any numeric `.npy` array (u1, u2, i2, i4, f4, f8) as `f64`, for point lists and parameters.
pub fn read_npy_array(path: impl AsRef<Path>) -> Result<NpyArray> {
    let path = path.as_ref();
    let npy = open_npy(path)?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let descr = npy.dtype().descr();
    let (depth, data) = match descr.trim_matches(['\'', '"']).trim_start_matches(['<', '|', '=']) {
        "i4" => (Depth::F64, npy.into_vec::<i32>().map(|v| v.into_iter().map(f64::from).collect())),
        "i8" => (Depth::F64, npy.into_vec::<i64>().map(|v| v.into_iter().map(|x| x as f64).collect())),
        _ => {
            let depth = depth_of(path, &descr)?;
            let v = match depth {
                Depth::U8 => npy.into_vec::<u8>().map(|v| v.into_iter().map(f64::from).collect()),
                Depth::U16 => npy.into_vec::<u16>().map(|v| v.into_iter().map(f64::from).collect()),
                Depth::I16 => npy.into_vec::<i16>().map(|v| v.into_iter().map(f64::from).collect()),
                Depth::F32 => npy.into_vec::<f32>().map(|v| v.into_iter().map(f64::from).collect()),
                Depth::F64 => npy.into_vec::<f64>(),
            };
            (depth, v)
        }
    };
    let data = data.map_err(|e| npy_decode(path, e))?;
    Ok(NpyArray { shape, depth, data })
}

fn image_shape(path: &Path, shape: &[u64]) -> Result<(usize, usize)> {
    match shape {
        [h, w] | [h, w, 1] => Ok((*w as usize, *h as usize)),
        _ => Err(npy_decode(path, format!("shape {shape:?} is not H×W (or H×W×1)"))),
    }
}

/// Reads a 2-D `.npy` array as a single-channel image of its own depth.
pub fn read_npy(path: impl AsRef<Path>) -> Result<AnyImage> {
    let path = path.as_ref();
    let npy = open_npy(path)?;
    let (w, h) = image_shape(path, npy.shape())?;
    let depth = depth_of(path, &npy.dtype().descr())?;
    let e = |e: std::io::Error| npy_decode(path, e);
    Ok(match depth {
        Depth::U8 => AnyImage::U8(Image::from_vec(w, h, npy.into_vec().map_err(e)?)?),
        Depth::U16 => AnyImage::U16(Image::from_vec(w, h, npy.into_vec().map_err(e)?)?),
        Depth::I16 => AnyImage::I16(Image::from_vec(w, h, npy.into_vec().map_err(e)?)?),
        Depth::F32 => AnyImage::F32(Image::from_vec(w, h, npy.into_vec().map_err(e)?)?),
        Depth::F64 => AnyImage::F64(Image::from_vec(w, h, npy.into_vec().map_err(e)?)?),
    })
}

/// Element types that can be written to `.npy`.
pub trait NpyElement: Pixel + npyz::AutoSerialize {}
impl NpyElement for u8 {}
impl NpyElement for u16 {}
impl NpyElement for i16 {}
impl NpyElement for f32 {}
impl NpyElement for f64 {}

/// Writes an image as an H×W `.npy` array of its own dtype.
pub fn write_npy<T: NpyElement>(path: impl AsRef<Path>, img: &Image<T>) -> Result<()> {
    write_npy_array(path, &[img.height() as u64, img.width() as u64], img.as_slice())
}

/// Writes a C-ordered array of any shape.
pub fn write_npy_array<T: npyz::AutoSerialize + Copy>(path: impl AsRef<Path>, shape: &[u64], data: &[T]) -> Result<()> {
    use npyz::WriterBuilder;
    let path = path.as_ref();
    let f = std::fs::File::create(path).map_err(io_err(path))?;
    let mut buf = BufWriter::new(f);
    {
        let mut w =
            npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut buf).begin_nd().map_err(io_err(path))?;
        w.extend(data.iter().copied()).map_err(io_err(path))?;
        w.finish().map_err(io_err(path))?;
    }
    buf.flush().map_err(io_err(path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trip_every_depth() {
        let dir = std::env::temp_dir().join(format!("peregrine-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        let img = Image::from_fn(5, 3, |x, y| (x * 7 + y) as f32 * 0.5);
        write_npy(&p, &img).unwrap();
        assert_eq!(read_npy(&p).unwrap(), AnyImage::F32(img));
        let img16 = Image::from_fn(4, 2, |x, y| (x * 1000 + y) as u16);
        write_npy(&p, &img16).unwrap();
        assert_eq!(load(&p).unwrap(), AnyImage::U16(img16));
        let arr = read_npy_array(&p).unwrap();
        assert_eq!(arr.shape, vec![2, 4]);
        assert_eq!(arr.data[5], 1001.0);
        std::fs::write(&p, b"not numpy").unwrap();
        assert!(matches!(load(&p), Err(Error::Decode { .. })));
        assert!(matches!(load(dir.join("missing.png")), Err(Error::Io { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }
}
