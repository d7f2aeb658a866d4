//! The AVX2 vertical pass of the SIFT blur, for builds with AVX2 and FMA and without AVX-512 (there
//! `wide::f32x16` is two `__m256`, and its loops kept every addition on the two add pipes of Zen 1 while the two
//! multiply pipes waited; for 21 and 27 taps they also stayed rolled, with `imul` line addresses and every ring
//! line loaded once per output row).
//!
//! ```text
//! two output rows, 16 columns a step, lines l[0..=|k|]:
//!     a_r = k[c]·l[c+r] + 0;  a_r += k[c+i]·(l[c+r+i] ⊕ l[c+r−i])  for i = 1..c   (r = 0, 1)
//!     ⊕ = vaddps for even i, vfmadd(x, 1, y) for odd i
//! ```
//! The same products and sums in the same order as the `wide` loop of `blur.rs`, hence the same output bit for
//! bit: `fma(x, 1, y)` rounds `x·1 + y = x + y` once, exactly as `x + y` does, but runs on the multiply pipes
//! (FP0/1) instead of the add pipes (FP2/3). The constant 1 goes through `black_box` so that LLVM does not turn
//! the FMA back into an addition. The taps are written out for each kernel length up to 31, and each tap loads
//! the two ring lines it brings in once for both rows ([`vstep`]). The horizontal pass stays with `wide`: written
//! out the same way for four vectors a step (to share the loads of neighbouring vectors) it spilled and measured
//! slower.

use core::arch::x86_64::*;
use std::hint::black_box;

use wide::f32x16;

use super::{L, Sink, aligned_head};

/// Lanes of one `__m256`.
const V: usize = 8;

/// `$body` for `$i = 1..=$c` written out (`$c <= 15`, a constant of the instance: the other arms fold away).
macro_rules! taps {
    ($c:expr, |$i:ident| $body:block) => {
        taps!(@ $c, $i, $body; 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    };
    (@ $c:expr, $i:ident, $body:block; $($n:literal)*) => {
        $(if $n <= $c {
            let $i: usize = $n;
            $body
        })*
    };
}

/// Calls `$f::<N, $generics>($args)` for the odd lengths 3..=31 and gives true, or gives false for other lengths.
macro_rules! by_len {
    ($n:expr, $f:ident $g:tt $args:tt) => {
        by_len!(@ $n, $f $g $args; 3 5 7 9 11 13 15 17 19 21 23 25 27 29 31)
    };
    (@ $n:expr, $f:ident $g:tt $args:tt; $($t:literal)*) => {
        match $n {
            $($t => {
                by_len!(@call $f, $t, $g, $args);
                true
            })*
            _ => false,
        }
    };
    (@call $f:ident, $t:literal, [$($g:ty),*], ($($a:expr),*)) => {
        $f::<$t $(, $g)*>($($a),*)
    };
}

/// Two vectors as the `f32x16` the sinks take (its lanes 0..8 from `a`, 8..16 from `b`).
#[inline(always)]
fn join(a: __m256, b: __m256) -> f32x16 {
    // SAFETY: without AVX-512, `f32x16` is `repr(C)` of two `f32x8` (each one `__m256`), 64 bytes of f32 lanes in
    // order, as `[__m256; 2]` is; every bit pattern is a valid f32.
    unsafe { std::mem::transmute::<[__m256; 2], f32x16>([a, b]) }
}

/// `a + b`, computed as `fma(a, one, b)` (`one` = 1 from `black_box`) when `fused`: the same value.
///
/// # Safety
/// AVX2 and FMA must be available (they are in the build: this module's cfg).
#[inline(always)]
unsafe fn sum(a: __m256, b: __m256, one: __m256, fused: bool) -> __m256 {
    // SAFETY: the caller's contract (the build has AVX2 and FMA).
    unsafe { if fused { _mm256_fmadd_ps(a, one, b) } else { _mm256_add_ps(a, b) } }
}

/// The taps as vectors, and a 1 the optimiser cannot see through (see [`sum`]).
///
/// # Safety
/// AVX2 must be available.
#[inline(always)]
unsafe fn splat<const N: usize>(k: &[f32]) -> ([__m256; N], __m256) {
    assert_eq!(k.len(), N);
    // SAFETY: the caller's contract.
    unsafe {
        let mut kv = [_mm256_setzero_ps(); N];
        for (v, &k) in kv.iter_mut().zip(k) {
            *v = _mm256_set1_ps(k);
        }
        (kv, black_box(_mm256_set1_ps(1.0)))
    }
}

/// [`super::vpass_rows`] for two rows, `k.len()` in 3..=31 and `n >= 16`; false (nothing written) otherwise
/// (the one-row steps, one at most per band, stay with the `wide` loop).
#[inline(always)]
pub(super) fn vpass_rows<const R: usize, S: Sink>(
    k: &[f32],
    rows: &[f32],
    stride: usize,
    n: usize,
    sinks: &mut [S; R],
) -> bool {
    let Ok(sinks) = <&mut [S; 2]>::try_from(&mut sinks[..]) else {
        return false;
    };
    n >= L && by_len!(k.len(), vpass_n[S](k, rows, stride, n, sinks))
}

/// [`vpass_rows`] with `N` taps: two rows of 16 columns a step.
#[inline(always)]
fn vpass_n<const N: usize, S: Sink>(k: &[f32], rows: &[f32], stride: usize, n: usize, sinks: &mut [S; 2]) {
    assert!(k.len() == N && n >= L && n <= stride && rows.len() >= N * stride + n);
    let p = rows.as_ptr();
    // SAFETY: AVX2 and FMA are in the build (this module's cfg).
    let (kv, one) = unsafe { splat::<N>(k) };
    let head = aligned_head(sinks[0].addr());
    let (mut x, mut first) = (0, head > 0);
    loop {
        let xs = x.min(n - L);
        // SAFETY: AVX2 and FMA are in the build; `vstep` reads lines j <= N at columns below xs + 16 <= n, so
        // below N·stride + n <= rows.len() (asserted).
        let a = unsafe { vstep::<N>(&kv, one, p.add(xs), stride) };
        for (sink, a) in sinks.iter_mut().zip(a) {
            sink.vec(xs, join(a[0], a[1]));
        }
        if xs + L >= n {
            break;
        }
        (x, first) = (if first { head } else { x + L }, false);
    }
}

/// The 16 vertical-pass outputs of each of two rows from the lines `p[j·stride ..][.. 16]`, j <= N.
///
/// Tap i of row 0 reads lines c ± i, of row 1 lines c + 1 ± i: each tap loads the two new lines c − i and
/// c + 1 + i and keeps them for the next (the lines c + i + 1 and c − i of its row 0 and row 1). Between taps, the
/// line pointers and the four sums go through an empty `asm!` that LLVM must assume reads memory and changes
/// them: without it LLVM hoisted every load of the written-out taps to the top and spilled them to the stack
/// (slower than the `wide` loop); with it each tap's loads and arithmetic stay in their tap and the pointers are
/// one add each (the CPU still overlaps the taps).
///
/// # Safety
/// AVX2 and FMA must be available and those lines readable.
#[inline(always)]
unsafe fn vstep<const N: usize>(kv: &[__m256; N], one: __m256, p: *const f32, stride: usize) -> [[__m256; 2]; 2] {
    let c = N / 2;
    // SAFETY: the caller's contract: every line read below is <= N, every column < 16.
    unsafe {
        let at = |q: *const f32| [_mm256_loadu_ps(q), _mm256_loadu_ps(q.add(V))];
        let zero = _mm256_setzero_ps();
        let mut dn = p.add(c * stride);
        let mut up = dn.add(stride);
        // `hi`: line c + i of row 0's tap i; `lo`: line c + 1 − i of row 1's.
        let (mut lo, mut hi) = (at(dn), at(up));
        let mut a0 = [zero; 2];
        let mut a1 = [zero; 2];
        for v in 0..2 {
            a0[v] = _mm256_add_ps(_mm256_mul_ps(kv[c], lo[v]), zero);
            a1[v] = _mm256_add_ps(_mm256_mul_ps(kv[c], hi[v]), zero);
        }
        taps!(c, |i| {
            dn = dn.sub(stride);
            up = up.add(stride);
            std::arch::asm!(
                "/* {0} {1} {2} {3} {4} {5} */",
                inout(reg) dn,
                inout(reg) up,
                inout(ymm_reg) a0[0],
                inout(ymm_reg) a0[1],
                inout(ymm_reg) a1[0],
                inout(ymm_reg) a1[1],
                options(nostack, preserves_flags)
            );
            let (l, u) = (at(dn), at(up));
            for v in 0..2 {
                let t0 = sum(hi[v], l[v], one, i % 2 == 1);
                let t1 = sum(u[v], lo[v], one, i % 2 == 1);
                a0[v] = _mm256_add_ps(a0[v], _mm256_mul_ps(kv[c + i], t0));
                a1[v] = _mm256_add_ps(a1[v], _mm256_mul_ps(kv[c + i], t1));
            }
            #[allow(unused_assignments)] // the last tap's
            {
                (lo, hi) = (l, u);
            }
        });
        [a0, a1]
    }
}
