//! Histogram equalization, bit-exact to OpenCV 5.1's `equalizeHist`.
//!
//! ```text
//! hist  = 256-bin histogram of src
//! i     = first non-zero bin                      (the darkest grey present)
//! if hist[i] == N:  dst = src                     (a single-valued image is returned unchanged)
//! scale = 255f32 / (N − hist[i])                  (float32, as OpenCV)
//! lut[i] = 0;  lut[j > i] = round_half_even(f32(Σ_{i<k≤j} hist[k]) · scale)
//! dst   = lut[src]
//! ```
//!
//! The CDF excludes the darkest bin (not the textbook `cdf/N`). Tolerance against OpenCV: exact.
//!
//! Fast path: the histogram uses four interleaved sub-histograms fed from 8-byte loads (breaking the
//! store-to-load dependency on runs of equal pixels) and the bands run in parallel; the LUT is applied with AVX-512
//! VBMI byte permutes where the build has them (64 pixels per step, see `lut_into`), else 8 pixels a step from one
//! load. The output is written once, without a zero-fill first. The scalar oracle is one
//! histogram, one pass.

use std::mem::MaybeUninit;

use crate::error::Result;
use crate::image::{Image, ImageView};
use crate::par;
use crate::simd::{self, SimdLevel};

/// The 256-bin histogram of an 8-bit image.
///
/// ```
/// use peregrine_kernels::{Image, hist::calc_hist};
/// let img = Image::from_vec(3, 1, vec![0u8, 5, 5]).unwrap();
/// let h = calc_hist(img.view());
/// assert_eq!((h[0], h[5]), (1, 2));
/// ```
#[must_use]
pub fn calc_hist(src: ImageView<'_, u8>) -> [u32; 256] {
    match simd::level() {
        SimdLevel::Scalar => hist_scalar(src),
        SimdLevel::Wide => hist_fast(src),
    }
}

fn hist_scalar(src: ImageView<'_, u8>) -> [u32; 256] {
    let mut h = [0u32; 256];
    for r in src.rows() {
        for &v in r {
            h[v as usize] += 1;
        }
    }
    h
}

fn hist_rows_fast(src: ImageView<'_, u8>, rows: std::ops::Range<usize>) -> [u32; 256] {
    let mut h = [[0u32; 256]; 4];
    for y in rows {
        let r = src.row(y);
        // Eight pixels per load; pixel k goes to sub-histogram k % 4.
        let mut chunks = r.chunks_exact(8);
        for c in &mut chunks {
            let v = u64::from_le_bytes(c.try_into().expect("8 bytes"));
            let b = |k: u32| ((v >> (8 * k)) & 0xFF) as usize;
            h[0][b(0)] += 1;
            h[1][b(1)] += 1;
            h[2][b(2)] += 1;
            h[3][b(3)] += 1;
            h[0][b(4)] += 1;
            h[1][b(5)] += 1;
            h[2][b(6)] += 1;
            h[3][b(7)] += 1;
        }
        for &v in chunks.remainder() {
            h[0][v as usize] += 1;
        }
    }
    std::array::from_fn(|i| h[0][i] + h[1][i] + h[2][i] + h[3][i])
}

fn hist_fast(src: ImageView<'_, u8>) -> [u32; 256] {
    let n = par::threads();
    if n <= 1 || src.width() * src.height() < 256 * 1024 {
        return hist_rows_fast(src, 0..src.height());
    }
    use rayon::prelude::*;
    let band = src.height().div_ceil(n * 2);
    (0..src.height().div_ceil(band))
        .into_par_iter()
        .map(|b| hist_rows_fast(src, b * band..((b + 1) * band).min(src.height())))
        .reduce(|| [0u32; 256], |a, b| std::array::from_fn(|i| a[i] + b[i]))
}

/// The equalization look-up table for a histogram of `total` pixels (see the module doc).
fn equalize_lut(hist: &[u32; 256], total: u64) -> Option<[u8; 256]> {
    let i = hist.iter().position(|&c| c != 0)?;
    if u64::from(hist[i]) == total {
        return None;
    }
    let scale = 255.0f32 / (total - u64::from(hist[i])) as f32;
    let mut lut = [0u8; 256];
    let mut sum: u64 = 0;
    for j in i + 1..256 {
        sum += u64::from(hist[j]);
        lut[j] = (sum as f32 * scale).round_ties_even().clamp(0.0, 255.0) as u8;
    }
    Some(lut)
}

/// Writes `lut[s]` for every pixel `s` of `row` into `out` (of the same length; every element is written). With
/// AVX-512 VBMI in the build, 64 pixels at a time by two 128-entry byte permutes (`vpermt2b`, the low seven index
/// bits) and a blend on the top bit; the same table lookup, so the same bytes. Then 8 pixels a step ([`lut8`]).
fn lut_into(row: &[u8], lut: &[u8; 256], out: &mut [MaybeUninit<u8>]) {
    assert_eq!(row.len(), out.len());
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512vbmi", target_feature = "avx512bw"))]
    let (row, out) = {
        use core::arch::x86_64::*;
        // SAFETY: the four loads read lut[0..64], [64..128], [128..192], [192..256], inside the 256-byte table.
        let t = [0usize, 64, 128, 192].map(|o| unsafe { _mm512_loadu_si512(lut.as_ptr().add(o).cast()) });
        let mut oc = out.chunks_exact_mut(64);
        let mut rc = row.chunks_exact(64);
        for (o, c) in (&mut oc).zip(&mut rc) {
            // SAFETY: AVX-512 F/BW/VBMI are enabled for the whole build (the cfg above); `c` and `o` are 64 bytes
            // (a store into `MaybeUninit<u8>` slots initialises them).
            unsafe {
                let idx = _mm512_loadu_si512(c.as_ptr().cast());
                let lo = _mm512_permutex2var_epi8(t[0], idx, t[1]);
                let hi = _mm512_permutex2var_epi8(t[2], idx, t[3]);
                let r = _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi);
                _mm512_storeu_si512(o.as_mut_ptr().cast(), r);
            }
        }
        (rc.remainder(), oc.into_remainder())
    };
    // Eight pixels a step: one 8-byte load, eight lookups, one 8-byte store. On the Zen 1 machine writing into the
    // output slice (instead of appending to a Vec, whose capacity checks and spills were half the loop) made
    // `equalize_hist` 0.350 → 0.280 ms at 640×480 and 2.38 → 1.90 ms at 1080p (one thread, 11 interleaved rounds
    // of 1001-run medians, faster in 11 of 11).
    let mut oc = out.chunks_exact_mut(8);
    let mut rc = row.chunks_exact(8);
    for (o, c) in (&mut oc).zip(&mut rc) {
        for (o, v) in o.iter_mut().zip(lut8(c, lut)) {
            o.write(v);
        }
    }
    for (o, &s) in oc.into_remainder().iter_mut().zip(rc.remainder()) {
        o.write(lut[s as usize]);
    }
}

/// `lut[s]` for the 8 bytes `s` of `c`, from one 8-byte load.
#[inline(always)]
fn lut8(c: &[u8], lut: &[u8; 256]) -> [u8; 8] {
    let v = u64::from_le_bytes(c.try_into().expect("8 bytes"));
    (0..8).fold(0u64, |o, k| o | u64::from(lut[((v >> (8 * k)) & 0xFF) as usize]) << (8 * k)).to_le_bytes()
}

/// Equalizes the histogram of an 8-bit image (OpenCV `equalizeHist`).
///
/// A single-valued image is returned unchanged, as in OpenCV. Errors on an empty image.
///
/// ```
/// use peregrine_kernels::{Image, hist::equalize_hist};
/// let img = Image::from_vec(4, 1, vec![10u8, 20, 20, 30]).unwrap();
/// assert_eq!(equalize_hist(img.view()).unwrap().as_slice(), &[0, 170, 170, 255]);
/// ```
pub fn equalize_hist(src: ImageView<'_, u8>) -> Result<Image<u8>> {
    src.require_non_empty("equalize_hist")?;
    let hist = calc_hist(src);
    let total = (src.width() * src.height()) as u64;
    let Some(lut) = equalize_lut(&hist, total) else {
        return Ok(src.to_image());
    };
    let (w, n) = (src.width(), src.width() * src.height());
    // The output is written once, into uninitialised capacity (no zero-fill first), in row bands (in parallel when
    // the pool has more than one thread).
    let mut data: Vec<u8> = Vec::with_capacity(n);
    par::row_bands(&mut data.spare_capacity_mut()[..n], w, |rows, band| {
        for (y, d) in rows.zip(band.chunks_exact_mut(w)) {
            lut_into(src.row(y), &lut, d);
        }
    });
    // SAFETY: `row_bands` hands every row of the n = w·h slots to the closure exactly once (bands of whole rows
    // covering the slice), and `lut_into` writes every element of each row.
    unsafe { data.set_len(n) };
    Image::from_vec(w, src.height(), data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(w: usize, h: usize, stride: usize, seed: u64) -> Vec<u8> {
        let mut s = seed;
        (0..stride * h.max(1))
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                // A skewed distribution so that runs of equal values occur.
                ((s >> 56) as u8) / 3 + ((w % 7) as u8)
            })
            .collect()
    }

    #[test]
    fn fast_histogram_equals_scalar() {
        for w in 0..=3 * 32 + 3 {
            for h in 1..=5 {
                let stride = w + 3;
                let buf = noise(w, h, stride, (w * 31 + h) as u64);
                let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
                assert_eq!(hist_scalar(v), hist_rows_fast(v, 0..h), "{w}×{h}");
            }
        }
    }

    #[test]
    fn parallel_equals_sequential() {
        let (w, h) = (700, 500);
        let buf = noise(w, h, w, 9);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let a = par::with_threads(1, || equalize_hist(v).unwrap());
        let b = par::with_threads(3, || equalize_hist(v).unwrap());
        assert_eq!(a, b);
        assert_eq!(par::with_threads(3, || hist_fast(v)), hist_scalar(v));
    }

    #[test]
    fn lut_into_equals_indexing() {
        // Tolerance: exact. Every byte value through a scrambled table, lengths around the 8- and 64-byte chunks.
        let lut: [u8; 256] = std::array::from_fn(|i| (i as u8).wrapping_mul(167).wrapping_add(13));
        for n in [0, 1, 7, 8, 9, 63, 64, 65, 200, 256, 333] {
            let row: Vec<u8> = (0..n).map(|i| (i * 7 + n) as u8).collect();
            let mut out = vec![MaybeUninit::new(9u8); n];
            lut_into(&row, &lut, &mut out);
            // SAFETY: every element was initialised by `vec!` (and then written by `lut_into`).
            let got: Vec<u8> = out.iter().map(|v| unsafe { v.assume_init() }).collect();
            let want: Vec<u8> = row.iter().map(|&s| lut[s as usize]).collect();
            assert_eq!(got, want, "n = {n}");
        }
    }

    #[test]
    fn constant_images_are_unchanged() {
        for c in [0u8, 7, 128, 255] {
            let img = Image::filled(5, 3, c);
            assert_eq!(equalize_hist(img.view()).unwrap(), img);
        }
    }

    #[test]
    fn rounds_half_to_even_in_f32() {
        // 0 once, then 1 twice: lut[1] = 2·255/2 = 255; with values 0,1,2,2: scale 255/3, lut[1] = 85, lut[2] = 255.
        let img = Image::from_vec(4, 1, vec![0u8, 1, 2, 2]).unwrap();
        assert_eq!(equalize_hist(img.view()).unwrap().as_slice(), &[0, 85, 255, 255]);
    }

    #[test]
    fn empty_is_an_error() {
        let img = Image::<u8>::new(0, 4);
        assert!(equalize_hist(img.view()).is_err());
    }
}
