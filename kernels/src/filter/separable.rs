//! The f32 separable engine: row pass into an f32 ring, column pass, per band of rows.
//!
//! ```text
//! pad   = border-extended source row, converted to f32        (constant rows are all `cval`)
//! H[x]  = Σ_i kx[i] · pad[x + i]                               (anchor kx.len()/2, as OpenCV)
//! D[x]  = delta + Σ_j ky[j] · H_{y + j − ay}[x]
//! ```
//!
//! Both passes fold symmetric and antisymmetric kernels in OpenCV's order (`SymmRowSmallFilter`,
//! `SymmColumnFilter`): symmetric `s = k[c]·S[c] (+ delta); s += k[c+i]·(S[c+i] + S[c−i])`, antisymmetric
//! `s = (0 | delta); s += k[c+i]·(S[c+i] − S[c−i])`, general `s = (0 | delta); s += k[i]·S[i]`. Every operation is a
//! separate f32 multiply or add (no FMA), so the `wide` path (f32x16) equals the scalar oracle bit for bit.
//! Against OpenCV (whose vector code may fuse multiply-adds) the difference is a few f32 ulp of the sum of
//! |k|·|x|, well inside the rtol 1e-6 of the callers.

use super::engine::{self, Rows, Symmetry, symmetry};
use crate::border::Border;
use crate::image::{Image, ImageView, Pixel};
use crate::simd::{SimdLevel, ld16};
use std::mem::MaybeUninit;
use wide::f32x16;

/// Lanes of the `wide` path (AVX-512 registers with `target-cpu=native` here).
const L: usize = 16;

/// An output slot a pass writes: an `f32`, or an uninitialised `f32` of an image being built (no zero-fill).
pub(crate) trait Slot: Send + Sized {
    /// Stores `v`.
    fn put(&mut self, v: f32);
    /// The slots as a raw `f32` pointer (both types have the layout of `f32`), for vector stores only (the
    /// AVX-512 and AVX2 passes; other builds never call it).
    #[cfg_attr(not(any(target_feature = "avx512f", target_feature = "avx2")), allow(dead_code))]
    fn f32_ptr(s: &mut [Self]) -> *mut f32;
}

impl Slot for f32 {
    #[inline(always)]
    fn put(&mut self, v: f32) {
        *self = v;
    }
    #[inline(always)]
    fn f32_ptr(s: &mut [Self]) -> *mut f32 {
        s.as_mut_ptr()
    }
}

impl Slot for MaybeUninit<f32> {
    #[inline(always)]
    fn put(&mut self, v: f32) {
        *self = MaybeUninit::new(v);
    }
    #[inline(always)]
    fn f32_ptr(s: &mut [Self]) -> *mut f32 {
        // `MaybeUninit<f32>` is `repr(transparent)` over `f32`.
        s.as_mut_ptr().cast()
    }
}

/// One 1-D pass over `n` outputs: `out[x] = init + Σ_i k[i]·src(i)[x]`, with `src(i)` the i-th input line, folded
/// per `sym`. Scalar oracle.
#[inline(always)]
fn pass_scalar<'a, O: Slot>(
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [O],
    from: usize,
) {
    let n = k.len();
    let c = n / 2;
    for x in from..out.len() {
        let s = match sym {
            Symmetry::Symmetric => {
                let mut s = k[c] * src(c)[x] + init;
                for i in 1..=c {
                    s += k[c + i] * (src(c + i)[x] + src(c - i)[x]);
                }
                s
            }
            Symmetry::Antisymmetric => {
                let mut s = init;
                for i in 1..=c {
                    s += k[c + i] * (src(c + i)[x] - src(c - i)[x]);
                }
                s
            }
            Symmetry::General => {
                let mut s = init;
                for i in 0..n {
                    s += k[i] * src(i)[x];
                }
                s
            }
        };
        out[x].put(s);
    }
}

/// The f32x16 version of [`pass_scalar`]; returns the number of outputs done: all of them when there are at
/// least 16 (the last vector overlaps the previous one and recomputes a few outputs to the same values), else 0
/// and the caller runs the scalar code.
#[inline(always)]
fn pass_wide<'a, O: Slot>(
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [O],
) -> usize {
    if out.len() < L {
        return 0;
    }
    engine::with_lines(k.len(), src, |lines| engine::specialize!(pass_wide_n, k, sym, init, lines, out));
    out.len()
}

#[inline(always)]
fn pass_wide_n<const N: usize>(k: &[f32], sym: Symmetry, init: f32, lines: &[&[f32]], out: &mut [impl Slot]) {
    let k = engine::fixed::<_, N>(k);
    let lines = engine::fixed::<_, N>(lines);
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    if N > 0 && sym != Symmetry::General {
        return z512::folded::<N>(k, sym == Symmetry::Symmetric, init, lines, out);
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(target_feature = "avx512f")))]
    if N > 0 && sym != Symmetry::General {
        return z256::folded::<N>(k, sym == Symmetry::Symmetric, init, lines, out);
    }
    let n = k.len();
    let c = n / 2;
    let vinit = f32x16::splat(init);
    let kv = |i: usize| f32x16::splat(k[i]);
    let n_out = out.len();
    for x in (0..n_out).step_by(L).map(|x| x.min(n_out - L)) {
        let s = match sym {
            Symmetry::Symmetric => {
                let mut s = kv(c) * ld16(lines[c], x) + vinit;
                for i in 1..=c {
                    s += kv(c + i) * (ld16(lines[c + i], x) + ld16(lines[c - i], x));
                }
                s
            }
            Symmetry::Antisymmetric => {
                let mut s = vinit;
                for i in 1..=c {
                    s += kv(c + i) * (ld16(lines[c + i], x) - ld16(lines[c - i], x));
                }
                s
            }
            Symmetry::General => {
                let mut s = vinit;
                for i in 0..n {
                    s += kv(i) * ld16(lines[i], x);
                }
                s
            }
        };
        for (d, v) in out[x..x + L].iter_mut().zip(s.to_array()) {
            d.put(v);
        }
    }
}

/// The folded passes of [`pass_wide_n`] in AVX-512 intrinsics with the line pointers hoisted out of the loop (the
/// `wide` loop reloaded and bounds-checked every line per vector and split each store in two): the same f32
/// multiplies and adds in the same order, so the results are bit-identical.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
mod z512 {
    use super::{L, Slot};
    use core::arch::x86_64::*;

    /// `out[x] = k[c]·l[c][x] + init + Σ_i k[c+i]·(l[c+i][x] + l[c−i][x])` (symmetric) or
    /// `init + Σ_i k[c+i]·(l[c+i][x] − l[c−i][x])` (antisymmetric), `N` taps; `out.len() >= 16`, the last vector
    /// overlapping the previous one.
    #[inline(always)]
    pub(super) fn folded<const N: usize>(
        k: &[f32],
        symmetric: bool,
        init: f32,
        lines: &[&[f32]],
        out: &mut [impl Slot],
    ) {
        let n_out = out.len();
        assert!(k.len() == N && lines.len() == N && n_out >= L && lines.iter().all(|l| l.len() >= n_out));
        let c = N / 2;
        // The line pointers one scalar load each: the optimizer otherwise gathers them with one masked vector load
        // from the slice array the caller has just stored field by field, a load that store forwarding cannot
        // serve, and every pass call stalled on it (measured: ~1/4 of a 160×120 f32 Gaussian).
        // SAFETY: `lines[i]` is a valid, aligned, initialised `&[f32]`; a volatile read of it is a plain read.
        let p: [*const f32; N] = std::array::from_fn(|i| unsafe { std::ptr::read_volatile(&lines[i]) }.as_ptr());
        let dst = Slot::f32_ptr(out);
        // SAFETY: AVX-512F is enabled for the whole build (the cfg above).
        let (kv, vinit): ([__m512; N], __m512) =
            unsafe { (std::array::from_fn(|i| _mm512_set1_ps(k[i])), _mm512_set1_ps(init)) };
        // The first vector at 0, then from the first 64-byte boundary of `dst` on, so that every later store is
        // one whole cache line (a store across two lines costs about twice as much; the outputs `head..16` are
        // computed twice, to the same values). When the lines have the phase of `dst` (the column pass over a
        // ring laid out by `engine::run_image`), their loads are whole lines too.
        let head = crate::simd::to_line(dst as usize, 4);
        let mut x = 0;
        let mut first = head > 0;
        loop {
            let xs = x.min(n_out - L);
            // SAFETY: AVX-512F is in the build; xs + 16 <= n_out <= every line's length (asserted) and the length
            // of `out`, whose slots have the layout of f32.
            unsafe {
                let s = if symmetric {
                    let mut s = _mm512_add_ps(_mm512_mul_ps(kv[c], _mm512_loadu_ps(p[c].add(xs))), vinit);
                    for i in 1..=c {
                        let pair = _mm512_add_ps(_mm512_loadu_ps(p[c + i].add(xs)), _mm512_loadu_ps(p[c - i].add(xs)));
                        s = _mm512_add_ps(s, _mm512_mul_ps(kv[c + i], pair));
                    }
                    s
                } else {
                    let mut s = vinit;
                    for i in 1..=c {
                        let pair = _mm512_sub_ps(_mm512_loadu_ps(p[c + i].add(xs)), _mm512_loadu_ps(p[c - i].add(xs)));
                        s = _mm512_add_ps(s, _mm512_mul_ps(kv[c + i], pair));
                    }
                    s
                };
                _mm512_storeu_ps(dst.add(xs), s);
            }
            if xs + L >= n_out {
                break;
            }
            x = if first { head } else { x + L };
            first = false;
        }
    }
}

/// The folded passes of [`pass_wide_n`] in AVX2 intrinsics, for builds without AVX-512: 8-lane vectors, the line
/// pointers hoisted, loop starts on the output's 32-byte boundaries (a 256-bit access within one 32-byte block
/// never crosses a cache line). `wide`'s `f32x16` on AVX2 is two 256-bit halves per operation with a bounds check
/// per line and vector, which ran 1.2× slower than OpenCV's f32 Gaussian here. Same multiplies and adds in the same
/// order as the scalar oracle, so the results are bit-identical.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(target_feature = "avx512f")))]
mod z256 {
    use super::{L, Slot};
    use core::arch::x86_64::*;

    /// Lanes of one `__m256`.
    const V: usize = 8;

    /// `out[x] = k[c]·l[c][x] + init + Σ_i k[c+i]·(l[c+i][x] + l[c−i][x])` (symmetric) or
    /// `init + Σ_i k[c+i]·(l[c+i][x] − l[c−i][x])` (antisymmetric), `N` taps; `out.len() >= 16` (the engine's
    /// lane count), the last vector overlapping the previous one.
    #[inline(always)]
    pub(super) fn folded<const N: usize>(
        k: &[f32],
        symmetric: bool,
        init: f32,
        lines: &[&[f32]],
        out: &mut [impl Slot],
    ) {
        let n_out = out.len();
        assert!(k.len() == N && lines.len() == N && n_out >= L && lines.iter().all(|l| l.len() >= n_out));
        let c = N / 2;
        // One scalar load per line pointer (see the AVX-512 version for why the volatile read).
        // SAFETY: `lines[i]` is a valid, aligned, initialised `&[f32]`; a volatile read of it is a plain read.
        let p: [*const f32; N] = std::array::from_fn(|i| unsafe { std::ptr::read_volatile(&lines[i]) }.as_ptr());
        let dst = Slot::f32_ptr(out);
        // SAFETY: AVX2 is enabled for the whole build (the cfg above).
        let (kv, vinit): ([__m256; N], __m256) =
            unsafe { (std::array::from_fn(|i| _mm256_set1_ps(k[i])), _mm256_set1_ps(init)) };
        // One vector at 0, then pairs of vectors from the first 32-byte boundary of `dst` on (outputs before it
        // computed twice, to the same values); the last pair overlaps the one before it. Two independent vectors a
        // step: with one, the step's overhead and the single add chain ran 1.3× slower than `wide`'s f32x16.
        let head = (32 - dst as usize % 32) % 32 / 4;
        // SAFETY: AVX2 is in the build; every `at(xs)` below has xs + 8 <= n_out <= every line's length
        // (asserted) and the length of `out`, whose slots have the layout of f32.
        // The taps written out (the specialised kernels have N = 3 or 5, c ≤ 2; LLVM kept a loop with the
        // constants reloaded from the stack otherwise).
        let at = |xs: usize| unsafe {
            let pair = |i: usize| {
                let (a, b) = (_mm256_loadu_ps(p[c + i].add(xs)), _mm256_loadu_ps(p[c - i].add(xs)));
                _mm256_mul_ps(kv[c + i], if symmetric { _mm256_add_ps(a, b) } else { _mm256_sub_ps(a, b) })
            };
            let mut s = if symmetric {
                _mm256_add_ps(_mm256_mul_ps(kv[c], _mm256_loadu_ps(p[c].add(xs))), vinit)
            } else {
                vinit
            };
            if c >= 1 {
                s = _mm256_add_ps(s, pair(1));
            }
            if c >= 2 {
                s = _mm256_add_ps(s, pair(2));
            }
            for i in 3..=c {
                s = _mm256_add_ps(s, pair(i));
            }
            s
        };
        // SAFETY: as above (n_out >= 16).
        unsafe { _mm256_storeu_ps(dst, at(0)) };
        let mut x = head;
        loop {
            let xs = x.min(n_out - 2 * V);
            let (a, b) = (at(xs), at(xs + V));
            // SAFETY: xs + 16 <= n_out.
            unsafe {
                _mm256_storeu_ps(dst.add(xs), a);
                _mm256_storeu_ps(dst.add(xs + V), b);
            }
            if xs + 2 * V >= n_out {
                break;
            }
            x += 2 * V;
        }
    }
}

/// Runs one pass at `level`.
#[inline]
fn pass<'a, O: Slot>(
    level: SimdLevel,
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [O],
) {
    let from = match level {
        SimdLevel::Scalar => 0,
        SimdLevel::Wide => pass_wide(k, sym, init, src, out),
    };
    pass_scalar(k, sym, init, src, out, from);
}

/// Horizontal pass of one padded line (`pad.len() == out.len() + k.len() − 1`).
pub(crate) fn row_pass(level: SimdLevel, k: &[f32], sym: Symmetry, pad: &[f32], out: &mut [f32]) {
    let w = out.len();
    pass(level, k, sym, 0.0, &|i| &pad[i..i + w], out);
}

/// Vertical pass over a window of ring rows (writes every element of `out`).
pub(crate) fn col_pass<O: Slot>(
    level: SimdLevel,
    k: &[f32],
    sym: Symmetry,
    delta: f32,
    rows: &Rows<'_, f32>,
    out: &mut [O],
) {
    debug_assert_eq!(rows.len(), k.len());
    pass(level, k, sym, delta, &|j| rows.get(j), out);
}

/// The `lo` left and `hi` right border outputs of a row pass over the source row `r` (`w = r.len() >= L + lo + hi`),
/// one vector each: a stack window of `L + lo + hi` padded values (`left[i]` / `right[i]` give the source column of
/// position `i − lo` / `w + i`, `None` = `cval`) goes through the same folded pass as the interior, and the outputs
/// that lie in the border are kept. The vector pass equals the scalar oracle bit for bit, so these are the values
/// the scalar engine computes. Kernels longer than [`MAX_FAST_BORDER`] taps take the scalar path.
#[inline]
fn border_outputs(
    k: &[f32],
    sym: Symmetry,
    left: &[Option<usize>],
    right: &[Option<usize>],
    r: &[f32],
    cval: f32,
    buf: &mut [f32],
) {
    engine::specialize!(border_outputs_n, k, sym, left, right, r, cval, buf)
}

/// Longest kernel whose border outputs use the stack window of [`border_outputs`].
const MAX_FAST_BORDER: usize = 33;

/// [`border_outputs`] with the kernel length a constant when `N > 0` (the tap loops unroll).
#[inline(always)]
fn border_outputs_n<const N: usize>(
    k: &[f32],
    sym: Symmetry,
    left: &[Option<usize>],
    right: &[Option<usize>],
    r: &[f32],
    cval: f32,
    buf: &mut [f32],
) {
    let k = engine::fixed::<_, N>(k);
    let (n, w) = (k.len(), r.len());
    let (lo, hi) = (n / 2, n - 1 - n / 2);
    debug_assert!(left.len() == lo && right.len() == hi && buf.len() == w && w >= L + lo + hi);
    let at = |a: &Option<usize>| a.map_or(cval, |i| r[i]);
    if n > MAX_FAST_BORDER {
        // Scalar outputs over a padded copy of the few positions they read.
        let pad: Vec<f32> = left.iter().map(at).chain(r[..lo + hi].iter().copied()).collect();
        pass_scalar(k, sym, 0.0, &|i| &pad[i..i + lo], &mut buf[..lo], 0);
        let pad: Vec<f32> = r[w - hi - lo..].iter().copied().chain(right.iter().map(at)).collect();
        pass_scalar(k, sym, 0.0, &|i| &pad[i..i + hi], &mut buf[w - hi..], 0);
        return;
    }
    let mut pad = [0f32; L + MAX_FAST_BORDER - 1];
    let mut out = [0f32; L];
    // Outputs 0..L from positions −lo..L+hi.
    for (p, a) in pad.iter_mut().zip(left) {
        *p = at(a);
    }
    pad[lo..lo + L + hi].copy_from_slice(&r[..L + hi]);
    engine::with_lines(n, |i| &pad[i..i + L], |lines| pass_wide_n::<N>(k, sym, 0.0, lines, &mut out));
    buf[..lo].copy_from_slice(&out[..lo]);
    // Outputs w−L..w from positions w−L−lo..w+hi.
    pad[..L + lo].copy_from_slice(&r[w - L - lo..]);
    for (p, a) in pad[L + lo..].iter_mut().zip(right) {
        *p = at(a);
    }
    engine::with_lines(n, |i| &pad[i..i + L], |lines| pass_wide_n::<N>(k, sym, 0.0, lines, &mut out));
    buf[w - hi..].copy_from_slice(&out[L - hi..]);
}

/// Per-band scratch of the f32 engine.
#[derive(Default)]
pub(crate) struct Scratch {
    pad: Vec<f32>,
}

/// [`filter`] for an f32 output: the column pass writes straight into the output row (no staging copy).
pub(crate) fn filter_f32<T: Pixel>(
    level: SimdLevel,
    src: ImageView<'_, T>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
) -> Image<f32> {
    if level == SimdLevel::Wide {
        return filter_f32_wide(src, kx, ky, delta, border, |_| None);
    }
    let (w, h) = src.size();
    let mut out = Image::<f32>::new(w, h);
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value() as f32;
    let row = |s: &mut Scratch, y: Option<usize>, buf: &mut [f32]| {
        engine::pad_row(&mut s.pad, y.map(|y| src.row(y)), w, lo, hi, border, cval, |v: T| v.to_f32());
        row_pass(level, kx, sx, &s.pad, buf);
    };
    let col = |rows: &Rows<'_, f32>, dst: &mut [f32]| col_pass(level, ky, sy, delta, rows, dst);
    engine::run::<f32, f32, Scratch, _, _>(out.as_mut_slice(), w, h, ky.len(), border, row, col);
    out
}

/// [`filter_f32`] of an f32 image: the `wide` row pass reads interior pixels straight from the source rows.
pub(crate) fn filter_f32_src(
    level: SimdLevel,
    src: ImageView<'_, f32>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
) -> Image<f32> {
    match level {
        SimdLevel::Scalar => filter_f32(level, src, kx, ky, delta, border),
        SimdLevel::Wide => filter_f32_wide(src, kx, ky, delta, border, |y| Some(src.row(y))),
    }
}

/// The `wide` f32 engine: row passes into the ring (in place from `f32_row(y)` when it gives the source row as
/// f32, else through a converted padded copy), column passes straight into an output that is never zero-filled.
fn filter_f32_wide<'a, T: Pixel>(
    src: ImageView<'a, T>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
    f32_row: impl Fn(usize) -> Option<&'a [f32]> + Sync + Send,
) -> Image<f32> {
    let (w, h) = src.size();
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value() as f32;
    let in_place = w >= kx.len() + L;
    // The source columns of the border positions −lo..0 and w..w+hi (`None` = the constant): the same for every
    // row, so computed once.
    let (left, right): (Vec<Option<usize>>, Vec<Option<usize>>) = if in_place {
        (
            (0..lo).map(|i| border.index(i as isize - lo as isize, w)).collect(),
            (0..hi).map(|i| border.index((w + i) as isize, w)).collect(),
        )
    } else {
        (Vec::new(), Vec::new())
    };
    let row = |s: &mut Scratch, y: Option<usize>, buf: &mut [f32]| match y.and_then(&f32_row) {
        Some(r) if in_place => {
            row_pass(SimdLevel::Wide, kx, sx, r, &mut buf[lo..w - hi]);
            border_outputs(kx, sx, &left, &right, r, cval, buf);
        }
        _ => {
            engine::pad_row(&mut s.pad, y.map(|y| src.row(y)), w, lo, hi, border, cval, |v: T| v.to_f32());
            row_pass(SimdLevel::Wide, kx, sx, &s.pad, buf);
        }
    };
    let col = |rows: &Rows<'_, f32>, dst: &mut [MaybeUninit<f32>]| col_pass(SimdLevel::Wide, ky, sy, delta, rows, dst);
    engine::run_image::<f32, f32, Scratch, _, _>(w, h, ky.len(), border, row, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(n: usize, len: usize, seed: u32) -> Vec<Vec<f32>> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                (0..len)
                    .map(|_| {
                        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                        (s >> 8) as f32 / (1u32 << 24) as f32 - 0.3
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn wide_pass_equals_scalar_bit_for_bit() {
        // Tolerance: exact. Both paths do the same f32 multiplies and adds in the same order (no FMA).
        let kernels: [&[f32]; 5] =
            [&[1.0], &[0.25, 0.5, 0.25], &[-1.0, 0.0, 1.0], &[0.1, 0.7, -0.3, 0.2], &[0.05, 0.2, 0.5, 0.2, 0.05]];
        for k in kernels {
            let sym = symmetry(k);
            for w in 0..=3 * L + 3 {
                let pad = lines(1, w + k.len() - 1, w as u32 + 7).remove(0);
                let (mut a, mut b) = (vec![0.0; w], vec![0.0; w]);
                row_pass(SimdLevel::Scalar, k, sym, &pad, &mut a);
                row_pass(SimdLevel::Wide, k, sym, &pad, &mut b);
                assert_eq!(a, b, "row k={k:?} w={w}");
                let ls = lines(k.len(), w, 3 + w as u32);
                let f = |j: usize| ls[j].as_slice();
                pass(SimdLevel::Scalar, k, sym, 0.5, &f, &mut a);
                pass(SimdLevel::Wide, k, sym, 0.5, &f, &mut b);
                assert_eq!(a, b, "col k={k:?} w={w}");
            }
        }
    }

    #[test]
    fn wide_engine_equals_scalar_oracle() {
        // Tolerance: exact (same f32 operations per output in both engines). Widths 1..=3·16+3 and a few wide
        // ones, heights 1..=5, a strided offset view, every border, 1-, 3-, 4-, 5-, 13-, 21- and 37-tap kernels
        // (border outputs from the stack window up to `MAX_FAST_BORDER` taps, from scalar code beyond); the
        // in-place f32 source path and the converted (u8) path; 3 threads equal 1 thread.
        let k13: Vec<f32> = (0..13).map(|i| 1.0 / (1.0 + (i as f32 - 6.0).abs())).collect();
        let k21: Vec<f32> = (0..21).map(|i| 0.5 / (1.0 + (i as f32 - 10.0).abs())).collect();
        let k37: Vec<f32> = (0..37).map(|i| 0.3 / (1.0 + (i as f32 - 18.0).powi(2))).collect();
        let kernels: [(&[f32], &[f32]); 7] = [
            (&[0.0625, 0.25, 0.375, 0.25, 0.0625], &[0.0625, 0.25, 0.375, 0.25, 0.0625]),
            (&[-1.0, 0.0, 1.0], &[0.25, 0.5, 0.25]),
            (&[0.1, 0.7, -0.3, 0.2], &[1.0]),
            (&[1.0], &[0.05, 0.2, 0.5, 0.2, 0.05]),
            (&k13, &[0.25, 0.5, 0.25]),
            (&k21, &[1.0]),
            (&k37, &[1.0]),
        ];
        let borders = [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(0.7)];
        let widths: Vec<usize> = (1..=3 * L + 3).chain([100, 129]).collect();
        for (kx, ky) in kernels {
            for &w in &widths {
                for h in 1..=5 {
                    let stride = w + 3;
                    let data = lines(1, stride * h + 1, (w * 7 + h) as u32).remove(0);
                    let v = ImageView::new(&data[1..], w, h, stride).expect("view");
                    let bytes: Vec<u8> = data.iter().map(|&x| (x * 300.0).clamp(0.0, 255.0) as u8).collect();
                    let v8 = ImageView::new(&bytes[1..], w, h, stride).expect("view");
                    for b in borders {
                        let a = filter_f32(SimdLevel::Scalar, v, kx, ky, 0.25, b);
                        let c = filter_f32_src(SimdLevel::Wide, v, kx, ky, 0.25, b);
                        assert_eq!(a.as_slice(), c.as_slice(), "f32 {w}x{h} {b:?} {kx:?}");
                        let a = filter_f32(SimdLevel::Scalar, v8, kx, ky, 0.0, b);
                        let c = filter_f32(SimdLevel::Wide, v8, kx, ky, 0.0, b);
                        assert_eq!(a.as_slice(), c.as_slice(), "u8 {w}x{h} {b:?} {kx:?}");
                    }
                }
            }
        }
        let big = lines(1, 333 * 200, 5).remove(0);
        let v = ImageView::from_slice(&big, 333, 200).expect("view");
        let (k, _) = kernels[0];
        let f = || filter_f32_src(SimdLevel::Wide, v, k, k, 0.0, Border::Reflect101);
        let one = crate::par::with_threads(1, f);
        let three = crate::par::with_threads(3, f);
        assert_eq!(one.as_slice(), three.as_slice());
    }

    #[test]
    fn wide_pass_equals_scalar_at_every_output_phase() {
        // Tolerance: exact. The AVX-512 and AVX2 passes start their stores at the output's first 64- / 32-byte
        // boundary (the first vector at 0, the outputs before the boundary computed twice): every phase of the
        // output against a 64-byte line (16 f32 offsets into an over-allocated buffer), widths 16..=3·16+3, symmetric and
        // antisymmetric kernels (the kinds `folded` runs) of 3 and 5 taps.
        let kernels: [&[f32]; 4] =
            [&[0.25, 0.5, 0.25], &[-1.0, 0.0, 1.0], &[0.05, 0.2, 0.5, 0.2, 0.05], &[-0.5, -1.0, 0.0, 1.0, 0.5]];
        for k in kernels {
            let sym = symmetry(k);
            for w in L..=3 * L + 3 {
                let ls = lines(k.len(), w, 11 + w as u32);
                let f = |j: usize| ls[j].as_slice();
                let mut want = vec![0.0; w];
                pass(SimdLevel::Scalar, k, sym, 0.5, &f, &mut want);
                let mut buf = vec![f32::NAN; w + 2 * L];
                for phase in 0..L {
                    buf.iter_mut().for_each(|v| *v = f32::NAN);
                    let out = &mut buf[phase..phase + w];
                    pass(SimdLevel::Wide, k, sym, 0.5, &f, out);
                    assert_eq!(out, &want[..], "k={k:?} w={w} phase {phase}");
                }
            }
        }
    }

    #[test]
    fn symmetry_classes() {
        assert_eq!(symmetry(&[1.0f32, 2.0, 1.0]), Symmetry::Symmetric);
        assert_eq!(symmetry(&[-1.0f32, 0.0, 1.0]), Symmetry::Antisymmetric);
        assert_eq!(symmetry(&[1.0f32, 2.0]), Symmetry::General);
        assert_eq!(symmetry(&[1.0f32, 2.0, 3.0]), Symmetry::General);
    }
}
