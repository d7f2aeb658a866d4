//! `pyr_down` row kernels: horizontal 5-tap pass at stride 2, then the vertical 5-tap pass.
//!
//! Both passes exist twice: a scalar oracle and a `wide` path. The integer (u8) passes are exact, so the two agree
//! bit for bit; the f32 passes add in the same order in both paths (no fused multiply-add), so they agree bit for
//! bit as well.

use crate::border::Border;
use crate::image::ImageView;
use std::mem::MaybeUninit;
use std::ops::Range;
use wide::{f32x8, u8x16, u16x16, u32x8};

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    not(all(target_feature = "avx512bw", target_feature = "avx512vl"))
))]
use super::z256 as zfast;
/// The intrinsics rows of the u8 band: AVX-512BW where the build has it, else AVX2 (every AVX-512BW build also
/// has AVX2, so the call sites need only `target_feature = "avx2"`).
#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl"))]
use super::z512 as zfast;

/// Horizontal taps `[1, 4, 6, 4, 1]` at stride 2, as OpenCV orders the sum: `6·s0 + 4·(s−1 + s+1) + s−2 + s+2`.
pub trait DownPixel: crate::Pixel {
    /// Row accumulator: `u16` for `u8` (max 16·255), `f32` for `f32`.
    type Acc: Copy + Default + Send + Sync;
    /// `out[x] = taps(src at 2x−2..=2x+2)` for every `x`, reading outside the row through `idx`.
    fn hrow_scalar(src: &[Self], idx: &dyn Fn(isize) -> usize, out: &mut [Self::Acc]);
    /// Same as [`hrow_scalar`](Self::hrow_scalar), interior in `wide` lanes.
    fn hrow_fast(src: &[Self], idx: &dyn Fn(isize) -> usize, out: &mut [Self::Acc]);
    /// `out[x] = descale(6·r2 + 4·(r1 + r3) + r0 + r4)`.
    fn vrow_scalar(r: [&[Self::Acc]; 5], out: &mut [MaybeUninit<Self>]);
    /// Same as [`vrow_scalar`](Self::vrow_scalar) in `wide` lanes.
    fn vrow_fast(r: [&[Self::Acc]; 5], out: &mut [MaybeUninit<Self>]);
    /// A whole band by a type-specific fast path; returns false when the type has none (then the row passes run).
    fn band_fast(
        _src: ImageView<'_, Self>,
        _border: Border,
        _rows: Range<usize>,
        _band: &mut [MaybeUninit<Self>],
        _stride: usize,
        _x_off: usize,
    ) -> bool {
        false
    }
}

/// u8 fast band: vertical pass first over whole source rows in `u16x16` lanes (exact, so the result equals the
/// horizontal-first oracle), then the stride-2 horizontal pass on the 16-bit sums read as `u32` pairs: the low half
/// of lane `j` is sum `2j`, the high half sum `2j + 1`, so three loads give the five taps of eight outputs.
fn band_fast_u8(
    src: ImageView<'_, u8>,
    border: Border,
    rows: Range<usize>,
    band: &mut [MaybeUninit<u8>],
    stride: usize,
    x_off: usize,
) {
    // vp[i] = vertical sum of source column i − 2; 32 spare entries keep whole-vector loads in bounds.
    VP.with(|c| match c.try_borrow_mut() {
        Ok(mut vp) => band_rows_u8(src, border, rows.clone(), band, stride, x_off, &mut vp),
        Err(_) => band_rows_u8(src, border, rows.clone(), band, stride, x_off, &mut Vec::new()),
    });
}

thread_local! {
    /// The vertical sums of one source row, kept per thread so that repeated calls allocate nothing.
    static VP: std::cell::RefCell<Vec<u16>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn band_rows_u8(
    src: ImageView<'_, u8>,
    border: Border,
    rows: Range<usize>,
    band: &mut [MaybeUninit<u8>],
    stride: usize,
    x_off: usize,
    vp: &mut Vec<u16>,
) {
    let (w, h) = src.size();
    let dw = w.div_ceil(2);
    vp.clear();
    vp.resize(w + 4 + 32, 0);
    let (six, four) = (u16x16::splat(6), u16x16::splat(4));
    let (lo16, rnd, four32, six32) = (u32x8::splat(0xFFFF), u32x8::splat(128), u32x8::splat(4), u32x8::splat(6));
    let idx = |p: isize, n: usize| border.index(p, n).unwrap_or(0);
    for (i, y) in rows.enumerate() {
        let r: [&[u8]; 5] = std::array::from_fn(|k| src.row(idx(2 * y as isize + k as isize - 2, h)));
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        let n0 = zfast::vertical(r, vp);
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        let n0 = 0;
        let n = w / 16 * 16;
        for x in (n0..n).step_by(16) {
            let l = |k: usize| u16x16::from(u8x16::from(&r[k][x..x + 16]));
            let v = l(2) * six + (l(1) + l(3)) * four + l(0) + l(4);
            vp[x + 2..x + 18].copy_from_slice(&v.to_array());
        }
        for x in n..w {
            let p = |k: usize| u16::from(r[k][x]);
            vp[x + 2] = p(2) * 6 + (p(1) + p(3)) * 4 + p(0) + p(4);
        }
        let (a, b) = (vp[2 + idx(-2, w)], vp[2 + idx(-1, w)]);
        let (c, d) = (vp[2 + idx(w as isize, w)], vp[2 + idx(w as isize + 1, w)]);
        (vp[0], vp[1], vp[w + 2], vp[w + 3]) = (a, b, c, d);
        let out = &mut band[i * stride + x_off..i * stride + x_off + dw];
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        let h0 = zfast::horizontal(vp, out);
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        let h0 = 0;
        let n = dw / 8 * 8;
        for x in (h0..n).step_by(8) {
            let pairs = |o: usize| u32x8::from_ne_bytes(u16x16::from(&vp[2 * x + o..2 * x + o + 16]).to_ne_bytes());
            let (p0, p1, p2) = (pairs(0), pairs(2), pairs(4));
            let s = (p0 & lo16) + (p2 & lo16) + ((p0 >> 16) + (p1 >> 16)) * four32 + (p1 & lo16) * six32 + rnd;
            let s: u32x8 = s >> 8;
            for (o, v) in out[x..x + 8].iter_mut().zip(s.to_array()) {
                *o = MaybeUninit::new(v as u8);
            }
        }
        for x in n..dw {
            let t = |k: usize| u32::from(vp[2 * x + k]);
            out[x] = MaybeUninit::new(((t(2) * 6 + (t(1) + t(3)) * 4 + t(0) + t(4) + 128) >> 8) as u8);
        }
    }
}

/// First and one-past-last `x` whose taps `2x−2..=2x+2` lie inside a row of `w` pixels.
#[inline]
fn interior(w: usize, dw: usize) -> (usize, usize) {
    let hi = if w >= 3 { ((w - 3) / 2 + 1).min(dw) } else { 0 };
    let lo = 1.min(hi);
    (lo, hi.max(lo))
}

impl DownPixel for u8 {
    type Acc = u16;

    fn band_fast(
        src: ImageView<'_, u8>,
        border: Border,
        rows: Range<usize>,
        band: &mut [MaybeUninit<u8>],
        stride: usize,
        x_off: usize,
    ) -> bool {
        band_fast_u8(src, border, rows, band, stride, x_off);
        true
    }

    fn hrow_scalar(src: &[u8], idx: &dyn Fn(isize) -> usize, out: &mut [u16]) {
        for (x, o) in out.iter_mut().enumerate() {
            let c = 2 * x as isize;
            let p = |d: isize| u16::from(src[idx(c + d)]);
            *o = p(0) * 6 + (p(-1) + p(1)) * 4 + p(-2) + p(2);
        }
    }

    fn hrow_fast(src: &[u8], idx: &dyn Fn(isize) -> usize, out: &mut [u16]) {
        let (lo, hi) = interior(src.len(), out.len());
        for x in (0..lo).chain(hi..out.len()) {
            let c = 2 * x as isize;
            let p = |d: isize| u16::from(src[idx(c + d)]);
            out[x] = p(0) * 6 + (p(-1) + p(1)) * 4 + p(-2) + p(2);
        }
        let mut x = lo;
        let (six, four) = (u16x16::splat(6), u16x16::splat(4));
        while x + 16 <= hi {
            // 35 source bytes starting at 2x−2 cover the taps of the 16 outputs.
            let s: &[u8; 35] = src[2 * x - 2..2 * x + 33].try_into().expect("35 bytes");
            let tap = |k: usize| u16x16::new(std::array::from_fn(|j| u16::from(s[2 * j + k])));
            let v = tap(2) * six + (tap(1) + tap(3)) * four + tap(0) + tap(4);
            out[x..x + 16].copy_from_slice(&v.to_array());
            x += 16;
        }
        for x in x..hi {
            let s = &src[2 * x - 2..2 * x + 3];
            let p = |k: usize| u16::from(s[k]);
            out[x] = p(2) * 6 + (p(1) + p(3)) * 4 + p(0) + p(4);
        }
    }

    fn vrow_scalar(r: [&[u16]; 5], out: &mut [MaybeUninit<u8>]) {
        for (x, o) in out.iter_mut().enumerate() {
            let s = u32::from(r[2][x]) * 6 + (u32::from(r[1][x]) + u32::from(r[3][x])) * 4;
            let s = s + u32::from(r[0][x]) + u32::from(r[4][x]);
            *o = MaybeUninit::new(((s + 128) >> 8) as u8);
        }
    }

    fn vrow_fast(r: [&[u16]; 5], out: &mut [MaybeUninit<u8>]) {
        // 16·4080 + 128 = 65 408 fits u16, so the whole sum stays in 16-bit lanes.
        let n = out.len() / 16 * 16;
        let (six, four, rnd) = (u16x16::splat(6), u16x16::splat(4), u16x16::splat(128));
        for x in (0..n).step_by(16) {
            let l = |k: usize| u16x16::from(&r[k][x..x + 16]);
            let v: u16x16 = (l(2) * six + (l(1) + l(3)) * four + l(0) + l(4) + rnd) >> 8;
            for (o, s) in out[x..x + 16].iter_mut().zip(v.to_array()) {
                *o = MaybeUninit::new(s as u8);
            }
        }
        let tail: [&[u16]; 5] = std::array::from_fn(|k| &r[k][n..]);
        Self::vrow_scalar(tail, &mut out[n..]);
    }
}

impl DownPixel for f32 {
    type Acc = f32;

    fn hrow_scalar(src: &[f32], idx: &dyn Fn(isize) -> usize, out: &mut [f32]) {
        for (x, o) in out.iter_mut().enumerate() {
            let c = 2 * x as isize;
            let p = |d: isize| src[idx(c + d)];
            *o = p(0) * 6.0 + (p(-1) + p(1)) * 4.0 + p(-2) + p(2);
        }
    }

    fn hrow_fast(src: &[f32], idx: &dyn Fn(isize) -> usize, out: &mut [f32]) {
        let (lo, hi) = interior(src.len(), out.len());
        for x in (0..lo).chain(hi..out.len()) {
            let c = 2 * x as isize;
            let p = |d: isize| src[idx(c + d)];
            out[x] = p(0) * 6.0 + (p(-1) + p(1)) * 4.0 + p(-2) + p(2);
        }
        let mut x = lo;
        let (six, four) = (f32x8::splat(6.0), f32x8::splat(4.0));
        while x + 8 <= hi {
            let s: &[f32; 19] = src[2 * x - 2..2 * x + 17].try_into().expect("19 floats");
            let tap = |k: usize| f32x8::new(std::array::from_fn(|j| s[2 * j + k]));
            let v = tap(2) * six + (tap(1) + tap(3)) * four + tap(0) + tap(4);
            out[x..x + 8].copy_from_slice(&v.to_array());
            x += 8;
        }
        for x in x..hi {
            let s = &src[2 * x - 2..2 * x + 3];
            out[x] = s[2] * 6.0 + (s[1] + s[3]) * 4.0 + s[0] + s[4];
        }
    }

    fn vrow_scalar(r: [&[f32]; 5], out: &mut [MaybeUninit<f32>]) {
        for (x, o) in out.iter_mut().enumerate() {
            *o = MaybeUninit::new((r[2][x] * 6.0 + (r[1][x] + r[3][x]) * 4.0 + r[0][x] + r[4][x]) * (1.0 / 256.0));
        }
    }

    fn vrow_fast(r: [&[f32]; 5], out: &mut [MaybeUninit<f32>]) {
        let n = out.len() / 8 * 8;
        let (six, four, sc) = (f32x8::splat(6.0), f32x8::splat(4.0), f32x8::splat(1.0 / 256.0));
        for x in (0..n).step_by(8) {
            let l = |k: usize| f32x8::from(&r[k][x..x + 8]);
            let v = (l(2) * six + (l(1) + l(3)) * four + l(0) + l(4)) * sc;
            for (o, s) in out[x..x + 8].iter_mut().zip(v.to_array()) {
                *o = MaybeUninit::new(s);
            }
        }
        let tail: [&[f32]; 5] = std::array::from_fn(|k| &r[k][n..]);
        Self::vrow_scalar(tail, &mut out[n..]);
    }
}
