//! Colour to grey, bit-exact to OpenCV 5.1's `cvtColor(…, COLOR_BGR2GRAY)` / `COLOR_RGB2GRAY` on 8-bit input.
//!
//! ```text
//! gray = (R·9798 + G·19235 + B·3735 + 2^14) >> 15        (15-bit fixed point, round half up)
//! ```
//!
//! The coefficients are 0.299, 0.587 and 0.114 scaled by 2^15 and rounded so that they sum to 2^15 exactly. Note
//! that `cv2.imread(…, IMREAD_GRAYSCALE)` does *not* use this formula (the decoder converts by its own), so the
//! golden for this kernel starts from the colour pixels.
//!
//! 16-bit colour uses the same integer formula on u32 (not golden-tested: OpenCV's 16U path is not covered by the
//! issue); float colour uses 0.299/0.587/0.114 in f32.

use crate::error::{Error, Result};
use crate::image::Image;
use crate::par;

const CR: u32 = 9798;
const CG: u32 = 19235;
const CB: u32 = 3735;
const ROUND: u32 = 1 << 14;

/// Channel order and count of an interleaved colour buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelOrder {
    /// R, G, B.
    Rgb,
    /// B, G, R (OpenCV's native order).
    Bgr,
    /// R, G, B, A (alpha ignored).
    Rgba,
    /// B, G, R, A (alpha ignored).
    Bgra,
}

impl ChannelOrder {
    /// Channels per pixel.
    pub fn channels(self) -> usize {
        match self {
            ChannelOrder::Rgb | ChannelOrder::Bgr => 3,
            ChannelOrder::Rgba | ChannelOrder::Bgra => 4,
        }
    }
    /// Offsets of (R, G, B) within a pixel.
    fn rgb_offsets(self) -> (usize, usize, usize) {
        match self {
            ChannelOrder::Rgb | ChannelOrder::Rgba => (0, 1, 2),
            ChannelOrder::Bgr | ChannelOrder::Bgra => (2, 1, 0),
        }
    }
}

/// Converts an interleaved 8-bit colour buffer to grey.
///
/// `stride` is the row pitch in bytes (≥ `width · channels`).
///
/// ```
/// use peregrine_kernels::color::{rgb_to_gray, ChannelOrder};
/// let px = [255u8, 0, 0, 0, 255, 0, 0, 0, 255];
/// let g = rgb_to_gray(&px, 3, 1, 9, ChannelOrder::Rgb).unwrap();
/// assert_eq!(g.as_slice(), &[76, 150, 29]);
/// ```
pub fn rgb_to_gray(data: &[u8], width: usize, height: usize, stride: usize, order: ChannelOrder) -> Result<Image<u8>> {
    const WHAT: &str = "rgb_to_gray";
    let cn = order.channels();
    let row_len = width.checked_mul(cn).ok_or(Error::invalid(WHAT, "width", width, "overflows"))?;
    if width == 0 || height == 0 {
        return Err(Error::EmptyImage { what: WHAT, width, height });
    }
    if stride < row_len {
        return Err(Error::StrideTooSmall { stride, width: row_len });
    }
    let needed = stride * (height - 1) + row_len;
    if data.len() < needed {
        return Err(Error::BufferTooSmall { len: data.len(), width: row_len, height, stride, needed });
    }
    let mut out = Image::<u8>::new(width, height);
    let simd = crate::simd::level() == crate::simd::SimdLevel::Wide;
    par::row_bands(out.as_mut_slice(), width, |rows, band| {
        for (i, y) in rows.enumerate() {
            let src = &data[y * stride..y * stride + row_len];
            let dst = &mut band[i * width..(i + 1) * width];
            if simd {
                row_simd(src, dst, order);
            } else {
                row_scalar(src, dst, order);
            }
        }
    });
    Ok(out)
}

/// The oracle: one pixel at a time.
fn row_scalar(src: &[u8], dst: &mut [u8], order: ChannelOrder) {
    let cn = order.channels();
    let (ro, go, bo) = order.rgb_offsets();
    for (d, p) in dst.iter_mut().zip(src.chunks_exact(cn)) {
        let v = u32::from(p[ro]) * CR + u32::from(p[go]) * CG + u32::from(p[bo]) * CB + ROUND;
        *d = (v >> 15) as u8;
    }
}

/// Eight pixels per step in `u32x8` lanes; the tail goes through [`row_scalar`].
fn row_simd(src: &[u8], dst: &mut [u8], order: ChannelOrder) {
    use wide::u32x8;
    let cn = order.channels();
    let (ro, go, bo) = order.rgb_offsets();
    let n = dst.len() / 8 * 8;
    let (cr, cg, cb, rnd) = (u32x8::splat(CR), u32x8::splat(CG), u32x8::splat(CB), u32x8::splat(ROUND));
    for (d, p) in dst[..n].chunks_exact_mut(8).zip(src[..n * cn].chunks_exact(8 * cn)) {
        let lane = |o: usize| u32x8::new(std::array::from_fn(|k| u32::from(p[k * cn + o])));
        let v: u32x8 = (lane(ro) * cr + lane(go) * cg + lane(bo) * cb + rnd) >> 15;
        for (o, x) in d.iter_mut().zip(v.to_array()) {
            *o = x as u8;
        }
    }
    row_scalar(&src[n * cn..], &mut dst[n..], order);
}

/// Converts interleaved 16-bit colour to grey with the same 15-bit formula (see the module doc).
pub fn rgb16_to_gray(data: &[u16], width: usize, height: usize, order: ChannelOrder) -> Result<Image<u16>> {
    let cn = order.channels();
    if width == 0 || height == 0 {
        return Err(Error::EmptyImage { what: "rgb16_to_gray", width, height });
    }
    if data.len() < width * height * cn {
        return Err(Error::BufferTooSmall {
            len: data.len(),
            width: width * cn,
            height,
            stride: width * cn,
            needed: width * height * cn,
        });
    }
    let (ro, go, bo) = order.rgb_offsets();
    let px = data.chunks_exact(cn).take(width * height);
    let v = px
        .map(|p| {
            let s =
                u64::from(p[ro]) * u64::from(CR) + u64::from(p[go]) * u64::from(CG) + u64::from(p[bo]) * u64::from(CB);
            ((s + u64::from(ROUND)) >> 15) as u16
        })
        .collect();
    Image::from_vec(width, height, v)
}

/// Converts interleaved float colour to grey with 0.299/0.587/0.114.
pub fn rgbf_to_gray(data: &[f32], width: usize, height: usize, order: ChannelOrder) -> Result<Image<f32>> {
    let cn = order.channels();
    if width == 0 || height == 0 {
        return Err(Error::EmptyImage { what: "rgbf_to_gray", width, height });
    }
    if data.len() < width * height * cn {
        return Err(Error::BufferTooSmall {
            len: data.len(),
            width: width * cn,
            height,
            stride: width * cn,
            needed: width * height * cn,
        });
    }
    let (ro, go, bo) = order.rgb_offsets();
    let v = data.chunks_exact(cn).take(width * height).map(|p| p[ro] * 0.299 + p[go] * 0.587 + p[bo] * 0.114).collect();
    Image::from_vec(width, height, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> u8 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 56) as u8
    }

    #[test]
    fn simd_equals_scalar_all_widths_and_orders() {
        let mut seed = 7;
        for order in [ChannelOrder::Rgb, ChannelOrder::Bgr, ChannelOrder::Rgba, ChannelOrder::Bgra] {
            let cn = order.channels();
            for w in 0..=3 * 8 + 3 {
                // Prefix offsets 0..3 put the row at every alignment.
                for off in 0..3 {
                    let src: Vec<u8> = (0..off + w * cn).map(|_| lcg(&mut seed)).collect();
                    let (mut a, mut b) = (vec![0; w], vec![0; w]);
                    row_scalar(&src[off..], &mut a, order);
                    row_simd(&src[off..], &mut b, order);
                    assert_eq!(a, b, "width {w} offset {off} {order:?}");
                }
            }
        }
    }

    #[test]
    fn extremes_and_errors() {
        let white = [255u8; 12];
        assert_eq!(rgb_to_gray(&white, 4, 1, 12, ChannelOrder::Bgr).unwrap().as_slice(), &[255; 4]);
        assert!(rgb_to_gray(&white, 0, 1, 12, ChannelOrder::Bgr).is_err());
        assert!(rgb_to_gray(&white, 4, 2, 12, ChannelOrder::Bgr).is_err());
        assert!(rgb_to_gray(&white, 4, 1, 8, ChannelOrder::Bgr).is_err());
    }

    #[test]
    fn parallel_equals_sequential() {
        let mut seed = 3;
        let (w, h) = (333, 211);
        let src: Vec<u8> = (0..w * h * 3).map(|_| lcg(&mut seed)).collect();
        let a = par::with_threads(1, || rgb_to_gray(&src, w, h, w * 3, ChannelOrder::Rgb).unwrap());
        let b = par::with_threads(3, || rgb_to_gray(&src, w, h, w * 3, ChannelOrder::Rgb).unwrap());
        assert_eq!(a, b);
    }
}
