//! Writing results: `.npy` with the array's own dtype, `.png` as 8-bit grey with a documented value mapping, and a
//! one-line JSON summary on stdout when no file is asked for.
//!
//! PNG mapping (`--png-scale`):
//! * `auto` (default): 8-bit results are written unchanged; any other depth (u16, i16, f32) is mapped linearly so
//!   that its minimum becomes 0 and its maximum 255 (a constant image becomes 0).
//! * `raw`: every value is rounded half to even and clamped to 0..=255 (OpenCV's `saturate_cast<uchar>`).
//! * `abs`: `|v| · 255 / max|v|`, rounded (a zero image stays 0): the usual view of a derivative.

use std::path::{Path, PathBuf};

use peregrine::kernels::io::{self, AnyImage};
use peregrine::{Error, Image};

use super::CliError;

/// How `.png` output maps values that are not 8-bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PngScale {
    /// 8-bit unchanged; other depths min..max → 0..255.
    Auto,
    /// Saturate: round half to even, clamp to 0..255.
    Raw,
    /// |v| scaled so that max|v| → 255.
    Abs,
}

/// Where an image result goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutKind {
    /// 8-bit PNG.
    Png,
    /// `.npy` with the result's own dtype.
    Npy,
}

/// Checks the output file's extension before any work is done (a usage error, exit code 2).
pub fn out_kind(path: &Path) -> Result<OutKind, CliError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(OutKind::Png),
        Some("npy") => Ok(OutKind::Npy),
        _ => Err(CliError::Usage(format!(
            "--out {}: the file name must end in .png or .npy",
            path.display()
        ))),
    }
}

/// Checks that a `--draw` file is a `.png`.
pub fn check_png(flag: &str, path: &Path) -> Result<(), CliError> {
    match out_kind(path) {
        Ok(OutKind::Png) => Ok(()),
        _ => Err(CliError::Usage(format!(
            "{flag} {}: the file name must end in .png",
            path.display()
        ))),
    }
}

fn map_u8<T: peregrine::kernels::Pixel>(img: &Image<T>, scale: PngScale) -> Image<u8> {
    let vals = img.as_slice();
    let sat = |v: f64| {
        if v.is_nan() {
            0
        } else {
            v.round_ties_even().clamp(0.0, 255.0) as u8
        }
    };
    match scale {
        PngScale::Raw => img.map(|v| sat(v.to_f64())),
        PngScale::Auto => {
            let finite = vals.iter().map(|v| v.to_f64()).filter(|v| v.is_finite());
            let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            if hi > lo {
                img.map(|v| sat((v.to_f64() - lo) * 255.0 / (hi - lo)))
            } else {
                img.map(|_| 0)
            }
        }
        PngScale::Abs => {
            let m = vals
                .iter()
                .map(|v| v.to_f64().abs())
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            if m > 0.0 {
                img.map(|v| sat(v.to_f64().abs() * 255.0 / m))
            } else {
                img.map(|_| 0)
            }
        }
    }
}

/// The 8-bit picture of `img` under `scale` (see the module doc).
pub fn to_png_u8(img: &AnyImage, scale: PngScale) -> Image<u8> {
    match img {
        AnyImage::U8(i) if scale != PngScale::Abs => i.clone(),
        AnyImage::U8(i) => map_u8(i, scale),
        AnyImage::U16(i) => map_u8(i, scale),
        AnyImage::I16(i) => map_u8(i, scale),
        AnyImage::F32(i) => map_u8(i, scale),
        AnyImage::F64(i) => map_u8(i, scale),
    }
}

/// Name of a depth as numpy spells it.
pub fn dtype_name(img: &AnyImage) -> &'static str {
    match img {
        AnyImage::U8(_) => "uint8",
        AnyImage::U16(_) => "uint16",
        AnyImage::I16(_) => "int16",
        AnyImage::F32(_) => "float32",
        AnyImage::F64(_) => "float64",
    }
}

fn stats<T: peregrine::kernels::Pixel>(img: &Image<T>) -> (f64, f64, f64) {
    let n = img.as_slice().len().max(1) as f64;
    let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for v in img.as_slice() {
        let v = v.to_f64();
        lo = lo.min(v);
        hi = hi.max(v);
        sum += v;
    }
    (lo, hi, sum / n)
}

/// Summary of an image result as one JSON object (size, dtype, min, max, mean).
pub fn summary(img: &AnyImage) -> serde_json::Value {
    let (lo, hi, mean) = match img {
        AnyImage::U8(i) => stats(i),
        AnyImage::U16(i) => stats(i),
        AnyImage::I16(i) => stats(i),
        AnyImage::F32(i) => stats(i),
        AnyImage::F64(i) => stats(i),
    };
    let (w, h) = img.size();
    serde_json::json!({ "width": w, "height": h, "dtype": dtype_name(img), "min": lo, "max": hi, "mean": mean })
}

/// Writes `img` to `out` (`.png` via `scale`, `.npy` as is), or prints its [`summary`] when `out` is `None`.
pub fn emit(img: &AnyImage, out: Option<&PathBuf>, scale: PngScale) -> Result<(), CliError> {
    let Some(path) = out else {
        println!("{}", summary(img));
        return Ok(());
    };
    match out_kind(path)? {
        OutKind::Png => io::save_png(path, &to_png_u8(img, scale))?,
        OutKind::Npy => write_npy(path, img)?,
    }
    Ok(())
}

fn write_npy(path: &Path, img: &AnyImage) -> Result<(), Error> {
    match img {
        AnyImage::U8(i) => io::write_npy(path, i),
        AnyImage::U16(i) => io::write_npy(path, i),
        AnyImage::I16(i) => io::write_npy(path, i),
        AnyImage::F32(i) => io::write_npy(path, i),
        AnyImage::F64(i) => io::write_npy(path, i),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_mappings() {
        let f = AnyImage::F32(Image::from_vec(4, 1, vec![-10.0, 0.0, 10.0, 300.0]).unwrap());
        assert_eq!(to_png_u8(&f, PngScale::Raw).as_slice(), &[0, 0, 10, 255]);
        assert_eq!(to_png_u8(&f, PngScale::Auto).as_slice(), &[0, 8, 16, 255]);
        assert_eq!(to_png_u8(&f, PngScale::Abs).as_slice(), &[8, 0, 8, 255]);
        let c = AnyImage::I16(Image::filled(3, 2, 7));
        assert_eq!(to_png_u8(&c, PngScale::Auto).as_slice(), &[0; 6]);
        let u = AnyImage::U8(Image::from_vec(2, 1, vec![3, 200]).unwrap());
        assert_eq!(to_png_u8(&u, PngScale::Auto).as_slice(), &[3, 200]);
        // Half-way values round to even, as saturate_cast<uchar>.
        let h = AnyImage::F32(Image::from_vec(2, 1, vec![76.5, 25.5]).unwrap());
        assert_eq!(to_png_u8(&h, PngScale::Raw).as_slice(), &[76, 26]);
    }

    #[test]
    fn extensions() {
        assert_eq!(out_kind(Path::new("a.PNG")).unwrap(), OutKind::Png);
        assert_eq!(out_kind(Path::new("a.npy")).unwrap(), OutKind::Npy);
        assert!(out_kind(Path::new("a.jpg")).is_err());
        assert!(out_kind(Path::new("a")).is_err());
    }
}
