//! The SIFT-private Gaussian blur: `GaussianBlur(src, (0, 0), σ, σ, BORDER_REFLECT_101)` on f32, optionally
//! writing the DoG `out − src` in the same pass.
//!
//! ```text
//! k      = f32(getGaussianKernel(cvRound(8σ+1)|1, σ))          (1 tap along a side of length 1, as OpenCV)
//! for each band of rows (in parallel), for each strip of columns (one strip up to RING_FLOATS / |k| columns):
//!     for y in band, two rows at a time:
//!         ring rows p = y−c..y+1+c:  H_p[x] = k[c]·s[c] + 0 + Σ_i k[c+i]·(s[c+i] + s[c−i]),  s = reflect101(row p)
//!         out[y'][x] = k[c]·H[c] + 0 + Σ_i k[c+i]·(H[c+i] + H[c−i])  for y' = y, y+1 (each H row loaded once)
//!         dog[y'][x] = out[y'][x] − src[y'][x]
//! ```
//!
//! The multiplies and adds are those of the crate's f32 separable engine (`filter::gaussian_blur`), in the same
//! order and without FMA, so the output equals `gaussian_blur` bit for bit (tested), and through it OpenCV within
//! the engine's tolerance (a few f32 ulp of Σ|k|·|x|). What differs is the schedule: the tap loops unroll for each
//! kernel length with the line addresses computed from one base pointer (the ring rows are stored twice so any
//! window of them is contiguous), the vertical pass makes two output rows per step (half the ring loads, which
//! come from L2 at 1280+ columns), the output is never zero-filled, and the DoG is produced while the blurred
//! row is in registers instead of in a separate pass over two layers; the vector loops store whole cache lines
//! from the output's first 64-byte boundary on, over a ring laid out with the output's phase (SIFT −3 % at
//! 640×480). Measured on 1280×960 (1 thread, loaded machine, minimum of 25): σ 1.23 (11 taps) 1.8 → 0.95 ms,
//! σ 3.09 (25 taps) 4.0–4.4 → 1.9–2.2 ms against `gaussian_blur`. Column strips that keep the ring in L1
//! (RING_FLOATS 4096–8192) measured slower than full rows, hence the large RING_FLOATS; fusing the multiply-adds
//! (FMA) gave 2–10 % on this blur but changes the output by ulps, so it is not used. Results do not depend on the
//! band layout (every output is the same expression of the input), hence not on the thread count.

use std::mem::MaybeUninit;

use rayon::prelude::*;
use wide::f32x16;

use super::mathf::prefetch_write;
use super::pool::Pool;
use crate::Border;
use crate::error::Result;
use crate::filter::{gaussian_kernel, gaussian_ksize_for_sigma};
use crate::image::Image;
use crate::{Depth, par};

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")))]
mod avx2;

/// Tests only: when set, the `wide` loops run where the AVX2 ones would (to compare and time the two).
#[cfg(test)]
static WIDE_ONLY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether the AVX2 loops may run (always, outside tests).
#[inline(always)]
#[allow(dead_code)] // unused in builds without the AVX2 loops
fn avx2_on() -> bool {
    #[cfg(test)]
    return !WIDE_ONLY.load(std::sync::atomic::Ordering::Relaxed);
    #[cfg(not(test))]
    true
}

const L: usize = 16;
/// Output rows per step of the vertical pass (each ring row loaded once for all of them).
const ROWS: usize = 2;
/// Floats of ring per strip (|k| rows of S columns): large, since narrower strips measured slower (module doc).
const RING_FLOATS: usize = 131072;

/// The f32 kernels (x, y) of `GaussianBlur(src, (0, 0), σ, σ)` for a `w × h` f32 image.
pub(crate) fn kernels(w: usize, h: usize, sigma: f64) -> Result<(Vec<f32>, Vec<f32>)> {
    let n = gaussian_ksize_for_sigma(sigma, Depth::F32);
    let k: Vec<f32> = gaussian_kernel(n, sigma)?.iter().map(|&v| v as f32).collect();
    let one = || vec![1.0f32];
    let kx = if w == 1 { one() } else { k.clone() };
    let ky = if h == 1 { one() } else { k };
    Ok((kx, ky))
}

/// Blurs `src` with σ; with `dog`, also returns `blurred − src`. The outputs' buffers come from `pool`.
pub(crate) fn blur(src: &Image<f32>, sigma: f64, dog: bool, pool: &Pool) -> Result<(Image<f32>, Option<Image<f32>>)> {
    let (w, h) = src.size();
    let (kx, ky) = kernels(w, h, sigma)?;
    Ok(blur_with(src, &kx, &ky, dog, pool))
}

/// [`blur`] with given odd symmetric kernels.
pub(crate) fn blur_with(
    src: &Image<f32>,
    kx: &[f32],
    ky: &[f32],
    dog: bool,
    pool: &Pool,
) -> (Image<f32>, Option<Image<f32>>) {
    let (w, h) = src.size();
    let n = w * h;
    let mut out: Vec<f32> = pool.take(n);
    let mut dv: Vec<f32> = if dog { pool.take(n) } else { Vec::new() };
    debug_assert!(out.is_empty() && dv.is_empty());
    if n > 0 {
        let o = &mut out.spare_capacity_mut()[..n];
        let d = if dog { Some(&mut dv.spare_capacity_mut()[..n]) } else { None };
        run_bands(src, kx, ky, o, d);
        // SAFETY: `run_bands` writes every element of `o` (and of `d`): each band covers its rows, each strip its
        // columns, and the vector passes write every column of a strip (the last vector overlapping).
        unsafe {
            out.set_len(n);
            if dog {
                dv.set_len(n);
            }
        }
    }
    let img = Image::from_vec(w, h, out).expect("w × h elements");
    let d = dog.then(|| Image::from_vec(w, h, dv).expect("w × h elements"));
    (img, d)
}

type Out<'a> = &'a mut [MaybeUninit<f32>];

fn run_bands(src: &Image<f32>, kx: &[f32], ky: &[f32], out: Out<'_>, dog: Option<Out<'_>>) {
    let (w, h) = src.size();
    let threads = par::threads();
    if threads <= 1 || w * h < 32 * 1024 {
        band(src, kx, ky, 0, out, dog);
        return;
    }
    // Two bands per thread; each band recomputes |k| − 1 ring rows, so bands are kept ≥ 2|k| rows.
    let rows = h.div_ceil(threads * 2).max(2 * ky.len()).min(h);
    let chunk = rows * w;
    match dog {
        Some(d) => out
            .par_chunks_mut(chunk)
            .zip(d.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(i, (o, d))| band(src, kx, ky, i * rows, o, Some(d))),
        None => out.par_chunks_mut(chunk).enumerate().for_each(|(i, o)| band(src, kx, ky, i * rows, o, None)),
    }
}

/// Rows `y0 .. y0 + out.len() / w` of the blur (and DoG), strip by strip.
fn band(src: &Image<f32>, kx: &[f32], ky: &[f32], y0: usize, out: Out<'_>, mut dog: Option<Out<'_>>) {
    let (w, h) = src.size();
    let y1 = y0 + out.len() / w;
    let (cx, cy) = (kx.len() / 2, ky.len() / 2);
    let nk = ky.len();
    let strip = (RING_FLOATS / nk / L * L).max(4 * L);
    // Fewer, wider strips when the last would be narrow.
    let nstrips = w.div_ceil(strip).max(1);
    let strip = w.div_ceil(nstrips);
    // The ring holds nk + ROWS − 1 rows (ROWS output rows per step), each stored twice (slots s and s + m) so that
    // the rows of a step are contiguous.
    let m = nk + ROWS - 1;
    // L spare floats: each strip's ring starts where its column 0 has the phase of the output's column x0 modulo
    // 64 bytes (see [`aligned_head`]); later rows of both keep that phase when `w` and `strip` are multiples of 16
    // (a speed matter only).
    let mut ring_buf = vec![0f32; 2 * m * strip + L];
    let mut pad = vec![0f32; strip + 2 * cx];
    let mut tags: Vec<Option<isize>> = vec![None; m];
    let data = src.as_slice();
    // The band's output addresses, for the write prefetches (addresses only: nothing is read through them).
    let (obase, dbase) = (out.as_ptr() as usize, dog.as_deref().map_or(0, |d| d.as_ptr() as usize));
    for x0 in (0..w).step_by(strip) {
        let x1 = (x0 + strip).min(w);
        let sw = x1 - x0;
        let off = crate::simd::phase_offset(ring_buf.as_ptr() as usize, obase + 4 * x0, 4);
        let ring = &mut ring_buf[off..off + 2 * m * strip];
        tags.iter_mut().for_each(|t| *t = None);
        let mut y = y0;
        while y < y1 {
            let step = if y + ROWS <= y1 { ROWS } else { 1 };
            let p0 = y as isize - cy as isize;
            for j in 0..nk + step - 1 {
                let p = p0 + j as isize;
                let slot = p.rem_euclid(m as isize) as usize;
                if tags[slot] == Some(p) {
                    continue;
                }
                tags[slot] = Some(p);
                let r = Border::Reflect101.index(p, h).expect("reflect-101 always maps inside");
                let row = &data[r * w..(r + 1) * w];
                let (lo, hi) = ring.split_at_mut((slot + m) * strip);
                let (ra, rb) = (&mut lo[slot * strip..slot * strip + sw], &mut hi[..sw]);
                // Columns [ia, ib) read the source row in place; the few within cx of an image edge go through a
                // reflect-101 padded copy.
                let ia = x0.max(cx).min(x1);
                let ib = x1.min(w.saturating_sub(cx)).max(ia);
                if ia < ib {
                    let mut sink = Ring { a: &mut ra[ia - x0..ib - x0], b: &mut rb[ia - x0..ib - x0] };
                    hpass(kx, &row[ia - cx..ib + cx], ib - ia, &mut sink);
                }
                for (a, b) in [(x0, ia), (ib, x1)] {
                    if a == b {
                        continue;
                    }
                    let (start, end) = (a as isize - cx as isize, (b + cx) as isize);
                    let (ca, cb) = (start.max(0), end.min(w as isize));
                    let pad = &mut pad[..b - a + 2 * cx];
                    pad[(ca - start) as usize..(cb - start) as usize].copy_from_slice(&row[ca as usize..cb as usize]);
                    for q in (start..ca).chain(cb..end) {
                        let c = Border::Reflect101.index(q, w).expect("reflect-101 always maps inside");
                        pad[(q - start) as usize] = row[c];
                    }
                    let mut sink = Ring { a: &mut ra[a - x0..b - x0], b: &mut rb[a - x0..b - x0] };
                    hpass(kx, pad, b - a, &mut sink);
                }
            }
            let first = p0.rem_euclid(m as isize) as usize;
            let rows = &ring[first * strip..];
            let band_rows = &mut out[(y - y0) * w..(y - y0 + step) * w];
            let src_rows = &data[y * w..(y + step) * w];
            let mut orows = band_rows.chunks_exact_mut(w).map(|r| &mut r[x0..x1]);
            let mut srows = src_rows.chunks_exact(w).map(|r| &r[x0..x1]);
            // Byte offset in the band of row r of this step `ROWS` rows further down, at column x0 (None past the
            // band's end): where the sinks write-prefetch.
            let ahead = |r: usize| {
                let yr = y - y0 + r + ROWS;
                (yr < y1 - y0).then_some(4 * (yr * w + x0))
            };
            match dog.as_deref_mut() {
                Some(d) => {
                    let mut drows = d[(y - y0) * w..(y - y0 + step) * w].chunks_exact_mut(w).map(|r| &mut r[x0..x1]);
                    let mut next = |r: usize| WithDog {
                        out: orows.next().expect("step rows"),
                        dog: drows.next().expect("step rows"),
                        src: srows.next().expect("step rows"),
                        ahead: ahead(r).map_or((0, 0), |o| (obase + o, dbase + o)),
                    };
                    if step == ROWS {
                        let mut sinks: [WithDog<'_>; ROWS] = std::array::from_fn(&mut next);
                        vpass_rows(ky, rows, strip, sw, &mut sinks);
                    } else {
                        vpass_rows(ky, rows, strip, sw, &mut [next(0)]);
                    }
                }
                None => {
                    let mut next = |r: usize| Plain(orows.next().expect("rows"), ahead(r).map_or(0, |o| obase + o));
                    if step == ROWS {
                        let mut sinks: [Plain<'_>; ROWS] = std::array::from_fn(&mut next);
                        vpass_rows(ky, rows, strip, sw, &mut sinks);
                    } else {
                        vpass_rows(ky, rows, strip, sw, &mut [next(0)]);
                    }
                }
            }
            y += step;
        }
    }
}

/// Where a pass puts its outputs: 16 at `x..x + 16` (`vec`) or one at `x` (`one`).
trait Sink {
    fn vec(&mut self, x: usize, v: f32x16);
    fn one(&mut self, x: usize, v: f32);
    /// Address of output 0 (where the vector loops align their stores).
    fn addr(&self) -> usize;
}

#[inline(always)]
fn load(s: &[f32], x: usize) -> f32x16 {
    assert!(x + L <= s.len());
    // SAFETY: x + 16 <= s.len() (asserted); f32x16 has the size of [f32; 16] and is read unaligned.
    unsafe { std::ptr::read_unaligned(s.as_ptr().add(x).cast::<f32x16>()) }
}

#[inline(always)]
fn put16(s: &mut [MaybeUninit<f32>], x: usize, v: f32x16) {
    assert!(x + L <= s.len());
    // SAFETY: x + 16 <= s.len() (asserted); the slots have the layout of f32; written unaligned.
    unsafe { std::ptr::write_unaligned(s.as_mut_ptr().add(x).cast::<f32x16>(), v) }
}

/// A ring row, stored twice (`a` and `b`, `|k|` rows apart) so that any `|k|` consecutive ring rows are
/// contiguous.
struct Ring<'a> {
    a: &'a mut [f32],
    b: &'a mut [f32],
}
/// An output row, and the address of the same columns `ROWS` rows further down (0: none; see [`WithDog`]).
struct Plain<'a>(&'a mut [MaybeUninit<f32>], usize);
/// An output row and its DoG row `out − src`.
struct WithDog<'a> {
    out: &'a mut [MaybeUninit<f32>],
    dog: &'a mut [MaybeUninit<f32>],
    src: &'a [f32],
    /// Addresses of the same columns `ROWS` rows further down in `out` and `dog` (0: none), asked for with a
    /// write prefetch so that their cache lines are owned by the time the next step stores there.
    ahead: (usize, usize),
}

impl Sink for Ring<'_> {
    #[inline(always)]
    fn vec(&mut self, x: usize, v: f32x16) {
        for r in [&mut *self.a, &mut *self.b] {
            assert!(x + L <= r.len());
            // SAFETY: x + 16 <= r.len() (asserted), written unaligned.
            unsafe { std::ptr::write_unaligned(r.as_mut_ptr().add(x).cast::<f32x16>(), v) }
        }
    }
    #[inline(always)]
    fn one(&mut self, x: usize, v: f32) {
        self.a[x] = v;
        self.b[x] = v;
    }
    fn addr(&self) -> usize {
        self.a.as_ptr() as usize
    }
}

impl Sink for Plain<'_> {
    #[inline(always)]
    fn vec(&mut self, x: usize, v: f32x16) {
        put16(self.0, x, v);
        if self.1 != 0 {
            prefetch_write(self.1 + 4 * x);
        }
    }
    #[inline(always)]
    fn one(&mut self, x: usize, v: f32) {
        self.0[x] = MaybeUninit::new(v);
    }
    fn addr(&self) -> usize {
        self.0.as_ptr() as usize
    }
}

impl Sink for WithDog<'_> {
    #[inline(always)]
    fn vec(&mut self, x: usize, v: f32x16) {
        put16(self.out, x, v);
        put16(self.dog, x, v - load(self.src, x));
        if self.ahead.0 != 0 {
            prefetch_write(self.ahead.0 + 4 * x);
            prefetch_write(self.ahead.1 + 4 * x);
        }
    }
    #[inline(always)]
    fn one(&mut self, x: usize, v: f32) {
        self.out[x] = MaybeUninit::new(v);
        self.dog[x] = MaybeUninit::new(v - self.src[x]);
    }
    fn addr(&self) -> usize {
        self.out.as_ptr() as usize
    }
}

/// Outputs before the first 64-byte boundary at or after the f32 output `addr`: the vector loops make their first
/// vector at 0 and the next ones from there (the outputs in between computed twice, to the same values), so that
/// every later store is one whole cache line, and so are the vertical pass's loads of a ring laid out with the
/// output's phase (`band`).
#[inline(always)]
fn aligned_head(addr: usize) -> usize {
    crate::simd::to_line(addr, 4)
}

/// Evaluates `$call` with `$kk = &k[..N]`, `N == k.len()` a constant for the odd lengths up to 31 (those of
/// SIFT's sigmas), so that the tap loops unroll; with `$kk = k` for other lengths.
macro_rules! by_len {
    ($k:ident, |$kk:ident| $call:expr) => {
        by_len!(@arms $k, $kk, $call; 1 3 5 7 9 11 13 15 17 19 21 23 25 27 29 31)
    };
    (@arms $k:ident, $kk:ident, $call:expr; $($t:literal)*) => {
        match $k.len() {
            $($t => {
                let $kk = &$k[..$t];
                $call
            })*
            _ => {
                let $kk = $k;
                $call
            }
        }
    };
}

/// The horizontal pass: `sink(x, k[c]·s[x+c] + 0 + Σ_{i=1..c} k[c+i]·(s[x+c+i] + s[x+c−i]))` for x < n, where
/// `s = line` (`line.len() >= n + |k| − 1`).
#[inline(always)]
fn hpass(k: &[f32], line: &[f32], n: usize, sink: &mut impl Sink) {
    assert!(line.len() + 1 >= n + k.len());
    let p = line.as_ptr();
    // SAFETY: tap i < |k| and x + 16 <= n, so every element read is below n + |k| − 1 <= line.len() (asserted).
    let v = |i: usize, x: usize| unsafe { std::ptr::read_unaligned(p.add(x + i).cast::<f32x16>()) };
    // SAFETY: tap i < |k| and x < n: the element is below n + |k| − 1 <= line.len() (asserted).
    let s = |i: usize, x: usize| unsafe { *p.add(x + i) };
    dispatch(k, n, sink, v, s);
}

/// The vertical pass of `R` consecutive output rows at once over `|k| + R − 1` lines `rows[j·stride..][..n]`:
/// output row `r` from lines `r..r + |k|`, each line loaded once for all rows.
#[inline(always)]
fn vpass_rows<const R: usize, S: Sink>(k: &[f32], rows: &[f32], stride: usize, n: usize, sinks: &mut [S; R]) {
    assert!(n <= stride && rows.len() >= (k.len() + R - 2) * stride + n);
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))]
    if avx2_on() && avx2::vpass_rows(k, rows, stride, n, sinks) {
        return;
    }
    let p = rows.as_ptr();
    // SAFETY: line j <= |k| + R − 2 and x + 16 <= n, so every element read is below (|k| + R − 2)·stride + n <=
    // rows.len() (asserted).
    let v = |j: usize, x: usize| unsafe { std::ptr::read_unaligned(p.add(j * stride + x).cast::<f32x16>()) };
    // SAFETY: line j <= |k| + R − 2 and x < n: the element is below (|k| + R − 2)·stride + n <= rows.len().
    let s = |j: usize, x: usize| unsafe { *p.add(j * stride + x) };
    by_len!(k, |kk| fold_rows(kk, n, sinks, v, s))
}

/// [`fold`] for `R` outputs: lines `r..r + |k|` give `sinks[r]`, with the same operations each.
#[inline(always)]
fn fold_rows<const R: usize, S: Sink>(
    k: &[f32],
    n: usize,
    sinks: &mut [S; R],
    v: impl Fn(usize, usize) -> f32x16,
    s: impl Fn(usize, usize) -> f32,
) {
    let c = k.len() / 2;
    if n < L {
        for x in 0..n {
            for (r, sink) in sinks.iter_mut().enumerate() {
                let mut a = k[c] * s(c + r, x) + 0.0;
                for i in 1..c + 1 {
                    a += k[c + i] * (s(c + r + i, x) + s(c + r - i, x));
                }
                sink.one(x, a);
            }
        }
        return;
    }
    let head = aligned_head(sinks[0].addr());
    let (mut x, mut first) = (0, head > 0);
    loop {
        let xs = x.min(n - L);
        let kc = f32x16::splat(k[c]);
        let mut a: [f32x16; R] = std::array::from_fn(|r| kc * v(c + r, xs) + f32x16::ZERO);
        for i in 1..c + 1 {
            let ki = f32x16::splat(k[c + i]);
            for (r, a) in a.iter_mut().enumerate() {
                *a += ki * (v(c + r + i, xs) + v(c + r - i, xs));
            }
        }
        for (sink, a) in sinks.iter_mut().zip(a) {
            sink.vec(xs, a);
        }
        if xs + L >= n {
            break;
        }
        (x, first) = (if first { head } else { x + L }, false);
    }
}

/// [`fold`] with the kernel length a constant for the lengths SIFT's default sigmas give (so the tap loops unroll).
#[inline(always)]
fn dispatch(
    k: &[f32],
    n: usize,
    sink: &mut impl Sink,
    v: impl Fn(usize, usize) -> f32x16,
    s: impl Fn(usize, usize) -> f32,
) {
    by_len!(k, |kk| fold(kk, n, sink, v, s))
}

/// `k·p + acc`, fused into one rounding when the build has FMA (then a single `vfmadd`; a default x86-64 build
/// compiles the unfused form and never calls the software `fmaf`).
#[inline(always)]
fn madd(k: f32, p: f32, acc: f32) -> f32 {
    acc + k * p
}

/// `sink(x, k[c]·t(c, x) + 0 + Σ_{i=1..c} k[c+i]·(t(c+i, x) + t(c−i, x)))` for x < n, with `t` = `v` (16 values
/// at x..x+16; the last vector overlapping the previous one) when n ≥ 16, else `s` (one value).
#[inline(always)]
fn fold(
    k: &[f32],
    n: usize,
    sink: &mut impl Sink,
    v: impl Fn(usize, usize) -> f32x16,
    s: impl Fn(usize, usize) -> f32,
) {
    let c = k.len() / 2;
    if n < L {
        for x in 0..n {
            let mut acc = k[c] * s(c, x) + 0.0;
            for i in 1..c + 1 {
                acc = madd(k[c + i], s(c + i, x) + s(c - i, x), acc);
            }
            sink.one(x, acc);
        }
        return;
    }
    let head = aligned_head(sink.addr());
    let (mut x, mut first) = (0, head > 0);
    loop {
        let xs = x.min(n - L);
        let mut acc = f32x16::splat(k[c]) * v(c, xs) + f32x16::ZERO;
        // `1..c + 1`, not `1..=c`: the inclusive range's exhaustion flag kept the tap loop from unrolling.
        for i in 1..c + 1 {
            // Fused (one rounding) exactly when `madd` is: `wide` fuses when the build has FMA.
            acc += f32x16::splat(k[c + i]) * (v(c + i, xs) + v(c - i, xs));
        }
        sink.vec(xs, acc);
        if xs + L >= n {
            break;
        }
        (x, first) = (if first { head } else { x + L }, false);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::gaussian_blur;

    fn noise(w: usize, h: usize, seed: u32) -> Image<f32> {
        let mut s = seed;
        Image::from_fn(w, h, |_, _| {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (s >> 8) as f32 / (1u32 << 16) as f32
        })
    }

    #[test]
    fn equals_gaussian_blur_bit_for_bit() {
        // Tolerance: exact. The same f32 products and sums in the same order as the general engine.
        // The outputs come from a pool whose buffers hold NaN from earlier use: no output may depend on them.
        let pool = Pool::default();
        let sizes = (1..=3 * L + 3).map(|w| (w, 1 + w % 5)).chain([(40, 37), (700, 9), (1500, 30), (13, 60)]);
        let nan = |w, h| Image::from_fn(w, h, |_, _| f32::NAN);
        for (w, h) in sizes {
            for sigma in [0.8, 1.2262735, 3.09] {
                let src = noise(w, h, (w * 31 + h) as u32);
                let want = gaussian_blur(src.view(), (0, 0), sigma, sigma, Border::Reflect101).unwrap();
                pool.give([nan(w, h), nan(w, h)]);
                let (got, dog) = blur(&src, sigma, true, &pool).unwrap();
                assert_eq!(got.as_slice(), want.as_slice(), "{w}x{h} sigma {sigma}");
                let d: Vec<f32> = want.as_slice().iter().zip(src.as_slice()).map(|(a, b)| a - b).collect();
                let dog = dog.unwrap();
                assert_eq!(dog.as_slice(), &d[..], "dog {w}x{h} sigma {sigma}");
                pool.give([nan(w, h)]);
                let (again, none) = blur(&src, sigma, false, &pool).unwrap();
                assert!(none.is_none());
                assert_eq!(again.as_slice(), want.as_slice());
            }
        }
    }

    #[test]
    fn fast_loops_equal_wide_loops() {
        // Tolerance: exact. Where the build has the AVX2 loops, they against the `wide` ones, for every kernel
        // length of SIFT's default sigmas (11, 13, 17, 21, 27 taps) and a few more (7, 31, 41), over widths around
        // the vector steps (16 and 32 outputs) and a row count that leaves a one-row last step.
        let sizes = [(16, 3), (17, 4), (31, 5), (32, 7), (33, 2), (47, 9), (64, 5), (97, 11), (1283, 7)];
        for (w, h) in sizes {
            for sigma in [0.8, 1.2262735, 1.5450850, 1.9465878, 2.4525057, 3.0901699, 3.6, 5.0] {
                let src = noise(w, h, (w * 7 + h) as u32);
                let run = |wide: bool| {
                    WIDE_ONLY.store(wide, std::sync::atomic::Ordering::Relaxed);
                    let (a, d) = blur(&src, sigma, true, &Pool::default()).unwrap();
                    WIDE_ONLY.store(false, std::sync::atomic::Ordering::Relaxed);
                    (a, d.unwrap())
                };
                let (a, b) = (run(false), run(true));
                assert_eq!(a.0.as_slice(), b.0.as_slice(), "{w}x{h} sigma {sigma}");
                assert_eq!(a.1.as_slice(), b.1.as_slice(), "dog {w}x{h} sigma {sigma}");
            }
        }
    }

    #[test]
    fn threads_do_not_change_the_result() {
        let src = noise(333, 250, 5);
        let f = || blur(&src, 2.0, true, &Pool::default()).unwrap();
        let (a, b) = (par::with_threads(1, f), par::with_threads(3, f));
        assert_eq!(a.0.as_slice(), b.0.as_slice());
        assert_eq!(a.1.unwrap().as_slice(), b.1.unwrap().as_slice());
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// `cargo test --release -p peregrine-kernels --lib sift::blur::timing -- --ignored --nocapture`
    /// (the minimum of 15 calls, 1 thread, outputs from a pool reused across calls as `Sift` does).
    #[test]
    #[ignore]
    fn blur_1280x960_and_3840x2160() {
        for (w, h) in [(1280, 960), (3840, 2160)] {
            let src = Image::from_fn(w, h, |x, y| ((x * 7 + y * 13) % 255) as f32);
            let pool = Pool::default();
            for sigma in [1.2262735, 3.0901699] {
                let t = |f: &dyn Fn()| {
                    let mut v: Vec<f64> = (0..15)
                        .map(|_| {
                            let s = std::time::Instant::now();
                            f();
                            s.elapsed().as_secs_f64() * 1e3
                        })
                        .collect();
                    v.sort_by(f64::total_cmp);
                    v[0] // the minimum: the run least disturbed by the other processes
                };
                let run = |dog| {
                    let (a, d) = blur(&src, sigma, dog, &pool).unwrap();
                    pool.give([a].into_iter().chain(d));
                };
                let (mut b, mut c, mut bw, mut cw) = (f64::MAX, f64::MAX, f64::MAX, f64::MAX);
                for _ in 0..3 {
                    for (wide, b, c) in [(false, &mut b, &mut c), (true, &mut bw, &mut cw)] {
                        WIDE_ONLY.store(wide, std::sync::atomic::Ordering::Relaxed);
                        *b = b.min(par::with_threads(1, || t(&|| run(false))));
                        *c = c.min(par::with_threads(1, || t(&|| run(true))));
                    }
                }
                WIDE_ONLY.store(false, std::sync::atomic::Ordering::Relaxed);
                let copy = par::with_threads(1, || {
                    t(&|| {
                        let mut v = pool.take(w * h);
                        v.extend_from_slice(src.as_slice());
                        pool.give_vec(v);
                    })
                });
                println!(
                    "{w}x{h} sigma {sigma}: sift blur {b:.2} ms, with dog {c:.2} ms (wide loops {bw:.2}, {cw:.2}); \
                     a copy of the image {copy:.2} ms"
                );
            }
        }
    }
}
