//! Box filter on f32, matching OpenCV `boxFilter(src, CV_32F, ksize, anchor=(-1,-1), normalize, borderType)`.
//!
//! ```text
//! R[y][x] = Σ_{i<kw} src[y][x + i − kw/2]                  (f64 running sum along the row, as OpenCV's RowSum)
//! S[y][x] = Σ_{j<kh} R[y + j − kh/2][x]                    (f64)
//! dst     = f32(S · (normalize ? 1/(kw·kh) : 1))
//! ```
//!
//! Even sizes put the anchor at `k/2`: the window is `[x − k/2, x + k/2 − 1]`, as OpenCV. Sums run in f64, as
//! OpenCV does for f32 input, so the only rounding that matters is the final cast: tolerance rtol 1e-6 (measured
//! differences are 1 f32 ulp at most where OpenCV's running column sum rounds differently). The column pass is a
//! direct f64x4 sum of the window (the row pass already makes the cost O(kh) per pixel, not O(kw·kh)).

use super::engine::{self, Rows};
use crate::Border;
use crate::error::{Error, Result, check_finite};
use crate::image::{Image, ImageView};
use crate::simd::{self, SimdLevel};
use wide::f64x4;

fn row_sum(pad: &[f64], out: &mut [f64]) {
    let k = pad.len() + 1 - out.len();
    let mut s: f64 = pad[..k].iter().sum();
    out[0] = s;
    for x in 1..out.len() {
        s += pad[x + k - 1] - pad[x - 1];
        out[x] = s;
    }
}

fn col_scalar(rows: &Rows<'_, f64>, scale: f64, out: &mut [f32], from: usize) {
    for x in from..out.len() {
        let mut s = 0.0;
        for j in 0..rows.len() {
            s += rows.get(j)[x];
        }
        out[x] = (s * scale) as f32;
    }
}

fn col_wide(rows: &Rows<'_, f64>, scale: f64, out: &mut [f32]) -> usize {
    let done = out.len() / 4 * 4;
    let vs = f64x4::splat(scale);
    let mut x = 0;
    while x < done {
        let mut s = f64x4::ZERO;
        for j in 0..rows.len() {
            let a: [f64; 4] = rows.get(j)[x..x + 4].try_into().expect("4 lanes");
            s += f64x4::new(a);
        }
        for (d, v) in out[x..x + 4].iter_mut().zip((s * vs).to_array()) {
            *d = v as f32;
        }
        x += 4;
    }
    done
}

pub(crate) fn box_with(
    level: SimdLevel,
    src: ImageView<'_, f32>,
    (kw, kh): (usize, usize),
    normalize: bool,
    border: Border,
) -> Image<f32> {
    let (w, h) = src.size();
    let scale = if normalize { 1.0 / (kw * kh) as f64 } else { 1.0 };
    let (lo, hi) = (kw / 2, kw - 1 - kw / 2);
    let mut out = Image::<f32>::new(w, h);
    let row = |pad: &mut Vec<f64>, y: Option<usize>, buf: &mut [f64]| {
        engine::pad_row(pad, y.map(|y| src.row(y)), w, lo, hi, border, border.value(), f64::from);
        row_sum(pad, buf);
    };
    let col = |rows: &Rows<'_, f64>, dst: &mut [f32]| {
        let from = match level {
            SimdLevel::Scalar => 0,
            SimdLevel::Wide => col_wide(rows, scale, dst),
        };
        col_scalar(rows, scale, dst, from);
    };
    engine::run::<f64, f32, Vec<f64>, _, _>(out.as_mut_slice(), w, h, kh, border, row, col);
    out
}

/// OpenCV `boxFilter(src, CV_32F, ksize=(w, h), anchor=(-1,-1), normalize, borderType)`.
///
/// The sum (or mean when `normalize`) of the `w × h` window around each pixel; even sizes are allowed, with the
/// anchor at `k/2`. Errors: empty image, a zero kernel dimension, non-finite border value.
///
/// ```
/// use peregrine_kernels::{Border, Image, filter::box_filter};
/// let img = Image::from_fn(4, 1, |x, _| x as f32);
/// let out = box_filter(img.view(), (2, 1), false, Border::Replicate)?;
/// assert_eq!(out.as_slice(), &[0.0, 1.0, 3.0, 5.0]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn box_filter(
    src: ImageView<'_, f32>,
    ksize: (usize, usize),
    normalize: bool,
    border: Border,
) -> Result<Image<f32>> {
    const WHAT: &str = "box_filter";
    src.require_non_empty(WHAT)?;
    for k in [ksize.0, ksize.1] {
        if k == 0 {
            return Err(Error::InvalidKernelSize { what: WHAT, ksize: 0, reason: "must be at least 1" });
        }
    }
    check_finite(WHAT, "border value", border.value())?;
    Ok(box_with(simd::level(), src, ksize, normalize, border))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::par;

    fn noise(n: usize, seed: u32) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                (s >> 8) as f32 / 4096.0 - 1000.0
            })
            .collect()
    }

    #[test]
    fn simd_equals_scalar_and_direct_sum() {
        // SIMD vs scalar: exact (same f64 adds in the same order). Against a direct f64 window sum through
        // Border::index: rtol 1e-6 + 1e-9 abs (the running row sum in f64 is exact to ~1e-12 at these magnitudes).
        for ksize in [(1, 1), (3, 3), (2, 4), (5, 1), (4, 4)] {
            for border in [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(2.0)] {
                for w in 1..=3 * 4 + 3 {
                    for h in 1..=5 {
                        let stride = w + 2;
                        let buf = noise(stride * h, (w * 13 + h) as u32);
                        let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
                        let a = box_with(SimdLevel::Scalar, v, ksize, true, border);
                        let b = box_with(SimdLevel::Wide, v, ksize, true, border);
                        assert_eq!(a, b);
                        let c = box_with(SimdLevel::Wide, v, ksize, false, border);
                        for y in 0..h {
                            for x in 0..w {
                                let mut s = 0.0f64;
                                for j in 0..ksize.1 {
                                    for i in 0..ksize.0 {
                                        let px = (x + i) as isize - (ksize.0 / 2) as isize;
                                        let py = (y + j) as isize - (ksize.1 / 2) as isize;
                                        s += match (border.index(px, w), border.index(py, h)) {
                                            (Some(xx), Some(yy)) => f64::from(v.row(yy)[xx]),
                                            _ => border.value(),
                                        };
                                    }
                                }
                                let g = f64::from(c.row(y)[x]);
                                assert!(
                                    (g - s).abs() <= 1e-6 * s.abs() + 1e-9,
                                    "{ksize:?} {border:?} {w}×{h} ({x},{y}): {g} vs {s}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn parallel_equals_sequential() {
        let (w, h) = (256, 200);
        let buf = noise(w * h, 5);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let a = par::with_threads(1, || box_filter(v, (4, 3), true, Border::Reflect101).unwrap());
        let b = par::with_threads(3, || box_filter(v, (4, 3), true, Border::Reflect101).unwrap());
        assert_eq!(a, b);
    }

    #[test]
    fn bad_input_is_an_error() {
        let img = Image::<f32>::new(3, 3);
        assert!(box_filter(img.view(), (0, 3), true, Border::Reflect101).is_err());
        assert!(box_filter(Image::<f32>::new(0, 3).view(), (3, 3), true, Border::Reflect101).is_err());
    }
}
