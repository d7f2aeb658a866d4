//! Gaussian image pyramids: `pyr_down` and `pyr_up`, bit-exact to OpenCV 5.1's `pyrDown` / `pyrUp`.
//!
//! ```text
//! pyr_down: dst is ((w+1)/2) × ((h+1)/2)
//!   k = [1, 4, 6, 4, 1]
//!   row(x)   = Σ_i k[i] · src(2x + i − 2, y')          horizontal first, source index through the border
//!   dst(x,y) = descale(Σ_j k[j] · row(x, 2y + j − 2))   u8: (s + 128) >> 8,  f32: s · (1/256)
//! pyr_up: dst is 2w × 2h
//!   dst(2x)   = src(x−1) + 6·src(x) + src(x+1)          (per axis, weights /8)
//!   dst(2x+1) = 4·src(x) + 4·src(x+1)
//!   u8: (s + 32) >> 6,  f32: s · (1/64)
//! ```
//!
//! Borders: `pyr_down` reads outside the source through [`Border`] (default [`Border::Reflect101`], applied
//! repeatedly, as OpenCV's `borderInterpolate`; `Reflect` and `Replicate` are offered too, `Constant` is refused as
//! in OpenCV). `pyr_up` only has OpenCV's default, whose two edges differ (measured on the cv2 wheel): index −1 reads
//! index 1 (reflect-101) but index `w` reads `w − 1` (replicate).
//!
//! Tolerance against OpenCV: u8 exact (every size, including 1×1, 1×N and N×1). f32 within 2 ulp (relative
//! 1.6e-7; measured max |Δ| 3.05e-5 on values up to 190, i.e. not the 1e-6 absolute asked for at that magnitude):
//! OpenCV's SIMD float pyramids add in an order we did not reproduce (five candidate orders were tried in numpy).
//!
//! Fast path, u8: vertical pass first over whole source rows in `u16x16` lanes, then the stride-2 horizontal pass
//! on the 16-bit sums read as `u32` pairs (even column in the low half, odd in the high half), eight outputs per
//! three loads (with AVX-512BW, `z512.rs`: 32 columns per vertical step, 16 outputs per horizontal step; with AVX2
//! and no AVX-512, `z256.rs`: 32 columns and 32 outputs per step, by multiply-adds). Integer
//! sums are exact, so this equals the horizontal-first scalar oracle bit for bit.
//! Fast path, f32: OpenCV's order (horizontal first, taps gathered into `f32x8`, then vertical `f32x8`), each source
//! row filtered once per band through a five-row cache.
//!
//! Parallelism: `pyr_down` writes an uninitialised output (no zero-fill pass) and splits its output rows over the
//! pool by a `rayon::join` tree whose leaves are pairs of threads sharing a run of rows from its two ends
//! ([`split_rows`], [`pair_rows`]): the caller starts at once and never waits for a thread that wakes late, and
//! each thread keeps the same end of the image from call to call. `pyr_up` uses [`crate::par::row_bands`]. Rows
//! never depend on who computes them, so results are identical whatever the thread count.

mod down;
mod up;
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    not(all(target_feature = "avx512bw", target_feature = "avx512vl"))
))]
mod z256;
#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl"))]
mod z512;

use crate::border::Border;
use crate::error::{Error, Result};
use crate::image::{Image, ImageView};
use crate::par;
use crate::simd::{self, SimdLevel};
use std::mem::MaybeUninit;
use std::ops::Range;

/// Pixel types the pyramid functions accept: `u8` and `f32`.
pub trait PyrPixel: down::DownPixel + up::UpPixel {}
impl PyrPixel for u8 {}
impl PyrPixel for f32 {}

/// Size of `pyr_down`'s output for a `w × h` source: `((w + 1) / 2, (h + 1) / 2)`.
///
/// ```
/// assert_eq!(peregrine_kernels::pyramid::pyr_down_size(5, 1), (3, 1));
/// ```
#[must_use]
pub fn pyr_down_size(width: usize, height: usize) -> (usize, usize) {
    (width.div_ceil(2), height.div_ceil(2))
}

fn check_border(what: &'static str, border: Border) -> Result<()> {
    if let Border::Constant(_) = border {
        return Err(Error::invalid(what, "border", format!("{border:?}"), "OpenCV's pyrDown has no constant border"));
    }
    Ok(())
}

/// Halves an image with the 5×5 Gaussian `[1,4,6,4,1]²/256` (OpenCV `pyrDown` with the default size and
/// `BORDER_REFLECT_101`).
///
/// ```
/// use peregrine_kernels::{Image, pyramid::pyr_down};
/// // cv2.pyrDown(np.array([[0, 255], [255, 0]], np.uint8)) == [[128]]
/// let img = Image::from_vec(2, 2, vec![0u8, 255, 255, 0]).unwrap();
/// assert_eq!(pyr_down(img.view()).unwrap().as_slice(), &[128]);
/// ```
pub fn pyr_down<T: PyrPixel>(src: ImageView<'_, T>) -> Result<Image<T>> {
    pyr_down_border(src, Border::Reflect101)
}

/// [`pyr_down`] with another border (`Reflect101`, `Reflect` or `Replicate`; `Constant` is an error).
pub fn pyr_down_border<T: PyrPixel>(src: ImageView<'_, T>, border: Border) -> Result<Image<T>> {
    src.require_non_empty("pyr_down")?;
    check_border("pyr_down", border)?;
    let (dw, dh) = pyr_down_size(src.width(), src.height());
    let n = dw * dh;
    // Uninitialised output: zero-filling it first was a serial pass over the whole output (6 % of the 1080p
    // time), and it made the caller's core own every output line before the other threads wrote theirs.
    let mut v: Vec<T> = Vec::with_capacity(n);
    down_into_uninit(src, border, simd::level(), &mut v.spare_capacity_mut()[..n], dw, 0);
    // SAFETY: `down_into_uninit` writes columns `0..dw` of every one of the `dh` rows of its `dw`-strided output
    // (`split_rows` hands out every row once, `down_band` writes each row's `dw` outputs; checked against the
    // scalar oracle by `pyramid::tests`), i.e. all of `v[..n]`.
    unsafe { v.set_len(n) };
    Image::from_vec(dw, dh, v)
}

/// Writes `pyr_down(src)` into `out`, whose rows are `stride` elements apart, at column `x_off`; runs bands of
/// rows in parallel. `out` holds exactly `dh` rows of `stride` elements.
pub(crate) fn down_into<T: PyrPixel>(
    src: ImageView<'_, T>,
    border: Border,
    level: SimdLevel,
    out: &mut [T],
    stride: usize,
    x_off: usize,
) {
    // SAFETY: `MaybeUninit<T>` has `T`'s layout, and the band code only ever stores initialised values through
    // the view (it never writes `MaybeUninit::uninit()`), so `out` stays initialised.
    let out = unsafe { &mut *(std::ptr::from_mut::<[T]>(out) as *mut [MaybeUninit<T>]) };
    down_into_uninit(src, border, level, out, stride, x_off);
}

/// [`down_into`] on an uninitialised output: writes columns `x_off..x_off + dw` of every row.
fn down_into_uninit<T: PyrPixel>(
    src: ImageView<'_, T>,
    border: Border,
    level: SimdLevel,
    out: &mut [MaybeUninit<T>],
    stride: usize,
    x_off: usize,
) {
    let (dw, dh) = pyr_down_size(src.width(), src.height());
    debug_assert!(out.len() == dh * stride && x_off + dw <= stride);
    split_rows(out, stride, 0..dh, par::threads(), &|rows, band| {
        down_band(src, border, level, rows, band, stride, x_off)
    });
}

/// Below this many output elements `pyr_down` runs on the calling thread.
const MIN_PARALLEL_ELEMS: usize = 32 * 1024;

/// Runs `f(rows, band)` over bands of `rows` on `parts` threads, by a tree of `rayon::join` whose leaves are pairs
/// of threads sharing one run of rows ([`pair_rows`]). Measured against `par::row_bands` (a `par_chunks_mut` over 4
/// bands per thread) on the 1080p bench: the second thread rarely got a band in time, the caller did nearly all of
/// them; here the caller never waits for it and each thread keeps its own end of the rows (and of the source, in
/// its own L2) from call to call.
fn split_rows<U: Send>(
    out: &mut [U],
    stride: usize,
    rows: Range<usize>,
    parts: usize,
    f: &(dyn Fn(Range<usize>, &mut [U]) + Sync),
) {
    let n = rows.len();
    if parts <= 1 || n < 2 || out.len() < MIN_PARALLEL_ELEMS {
        f(rows, out);
        return;
    }
    if parts == 2 {
        pair_rows(out, stride, rows, f);
        return;
    }
    let left = parts / 2;
    let mid = n * left / parts;
    let (a, b) = out.split_at_mut(mid * stride);
    let (ra, rb) = (rows.start..rows.start + mid, rows.start + mid..rows.end);
    rayon::join(|| split_rows(a, stride, ra, left, f), || split_rows(b, stride, rb, parts - left, f));
}

/// Rows per band of [`pair_rows`].
const PAIR_BAND_ROWS: usize = 16;

/// Two threads share `rows`: the caller takes bands from the top, the other thread (once it runs) from the bottom,
/// until they meet. Each band is taken once (a band's slot is emptied by whoever takes it; a thread stops at the
/// first band already taken, since the other one takes a contiguous run from its end), so the caller never waits
/// for a thread that wakes late, and a thread that does not run at all leaves every band to the caller.
fn pair_rows<U: Send>(out: &mut [U], stride: usize, rows: Range<usize>, f: &(dyn Fn(Range<usize>, &mut [U]) + Sync)) {
    let slots: Vec<std::sync::Mutex<Option<&mut [U]>>> = out[..rows.len() * stride]
        .chunks_mut(PAIR_BAND_ROWS * stride)
        .map(|b| std::sync::Mutex::new(Some(b)))
        .collect();
    let take = |i: usize| {
        let band = slots[i].lock().map_or(None, |mut s| s.take());
        if let Some(band) = band {
            let y0 = rows.start + i * PAIR_BAND_ROWS;
            f(y0..y0 + band.len() / stride, band);
            true
        } else {
            false
        }
    };
    rayon::join(|| (0..slots.len()).all(&take), || (0..slots.len()).rev().all(&take));
}

/// Output rows `rows` of `pyr_down(src)` into `band` (row `y` at `(y − rows.start) · stride + x_off`).
fn down_band<T: PyrPixel>(
    src: ImageView<'_, T>,
    border: Border,
    level: SimdLevel,
    rows: Range<usize>,
    band: &mut [MaybeUninit<T>],
    stride: usize,
    x_off: usize,
) {
    if level == SimdLevel::Wide && T::band_fast(src, border, rows.clone(), band, stride, x_off) {
        return;
    }
    let (w, h) = src.size();
    let dw = pyr_down_size(w, h).0;
    let xidx = |p: isize| border.index(p, w).unwrap_or(0);
    let mut bufs: Vec<Vec<T::Acc>> = (0..5).map(|_| vec![T::Acc::default(); dw]).collect();
    let mut tags: [Option<usize>; 5] = [None; 5];
    for (i, y) in rows.enumerate() {
        let need: [usize; 5] = std::array::from_fn(|k| border.index(2 * y as isize + k as isize - 2, h).unwrap_or(0));
        let mut map = [usize::MAX; 5];
        for k in 0..5 {
            if let Some(j) = tags.iter().position(|&t| t == Some(need[k])) {
                map[k] = j;
            }
        }
        for k in 0..5 {
            if map[k] != usize::MAX {
                continue;
            }
            // A buffer holding no row this output needs.
            let j = (0..5)
                .find(|&j| !map.contains(&j) && tags[j].is_none_or(|t| !need.contains(&t)))
                .expect("five buffers for at most five rows");
            let row = src.row(need[k]);
            match level {
                SimdLevel::Scalar => T::hrow_scalar(row, &xidx, &mut bufs[j]),
                SimdLevel::Wide => T::hrow_fast(row, &xidx, &mut bufs[j]),
            }
            tags[j] = Some(need[k]);
            for m in k..5 {
                if need[m] == need[k] {
                    map[m] = j;
                }
            }
        }
        let r: [&[T::Acc]; 5] = std::array::from_fn(|k| bufs[map[k]].as_slice());
        let out = &mut band[i * stride + x_off..i * stride + x_off + dw];
        match level {
            SimdLevel::Scalar => T::vrow_scalar(r, out),
            SimdLevel::Wide => T::vrow_fast(r, out),
        }
    }
}

/// Doubles an image with the `[1,4,6,4,1]` kernel on the zero-interleaved source (OpenCV `pyrUp`, default size and
/// border; see the module doc for its edge rule).
///
/// ```
/// use peregrine_kernels::{Image, pyramid::pyr_up};
/// let img = Image::filled(3, 2, 77u8);
/// let up = pyr_up(img.view()).unwrap();
/// assert_eq!(up.size(), (6, 4));
/// assert!(up.as_slice().iter().all(|&v| v == 77));
/// ```
pub fn pyr_up<T: PyrPixel>(src: ImageView<'_, T>) -> Result<Image<T>> {
    src.require_non_empty("pyr_up")?;
    let (w, h) = src.size();
    let mut out = Image::<T>::new(2 * w, 2 * h);
    let level = simd::level();
    par::row_bands(out.as_mut_slice(), 2 * w, |rows, band| up::up_band(src, level, rows, band));
    Ok(out)
}

#[cfg(test)]
mod tests;
