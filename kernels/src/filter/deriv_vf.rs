//! The fast path of the exact integer Sobel/Scharr (`u8 → i16`): vertical first, i16x32 lanes (AVX-512 here).
//!
//! ```text
//! V[x]  = Σ_j ky[j]·src_{y+j−ay}[x]          (i16, folded per the symmetry of ky)
//! D[x]  = delta + Σ_i kx[i]·V[x+i−ax]        (i16, folded per the symmetry of kx)
//! post: dst = saturate_i16(round_half_even(f32(D)·scale + delta))   (as super::deriv_int)
//! ```
//!
//! Used when `255·Σ|kx|·Σ|ky| + |delta| ≤ 32767` (every Sobel of ksize ≤ 5 and every Scharr), which bounds every
//! partial sum of either order, so the result equals the row-first oracle of [`super::deriv_int`] exactly. The
//! source rows are read in place and each output row is written once (see [`super::vfirst`]). With the constant
//! Sobel/Scharr taps (`post` absent) the kernel pair is picked once per image and [`pair_taps`] computes two output
//! rows a step ([`super::vfirst::run_pairs`]) with both passes in registers: no intermediate row, the pair shares
//! the loads of its common source lines, and source loads and output stores interleave in one loop. At 1080p,
//! where the 6 MB of input and output stream through L3, this took `sobel_i16` from 0.274 to 0.238 ms (medians
//! of 8 × 1000 interleaved runs, loaded machine, native build); at 640×480 (cache resident) it is unchanged.

use super::deriv_int::{fold, scale_round};
use super::engine::{self, Symmetry, symmetry};
use super::vfirst::{self, put};
use crate::border::Border;
use crate::image::{Image, ImageView};
use std::mem::MaybeUninit;
use wide::i16x32;

const L: usize = 32;

#[inline(always)]
fn ld8(s: &[u8], i: usize) -> i16x32 {
    let a: &[u8; L] = s[i..i + L].try_into().expect("32 bytes");
    i16x32::new(std::array::from_fn(|k| i16::from(a[k])))
}

/// [`ld8`] without the bounds check, for [`pair_vec`]'s inner loop (the check of each of its 8–20 loads was a
/// third of the loop's instructions).
///
/// # Safety
/// `i + 32 <= s.len()`.
#[inline(always)]
unsafe fn ld8_in(s: &[u8], i: usize) -> i16x32 {
    debug_assert!(i + L <= s.len());
    // Written as the widening loads themselves where the build has them: from the portable form (32 byte loads
    // gathered into a vector), LLVM sometimes merged the overlapping shifted loads of `pair_vec_across` into
    // byte shuffles and broadcasts, which made the one-pass 1080p Sobel/Scharr 24–37 % slower in a build where only
    // unrelated code had changed (Zen 1, interleaved A/B).
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512bw"))]
    // SAFETY: the caller guarantees `i + 32 <= s.len()`: the unaligned 32-byte load stays inside `s`; AVX-512 BW
    // is in the build; `i16x32` is one `__m512i` of 32 i16 lanes in order, like the widened bytes.
    return unsafe {
        use core::arch::x86_64::*;
        let v = _mm512_cvtepu8_epi16(_mm256_loadu_si256(s.as_ptr().add(i).cast()));
        std::mem::transmute::<__m512i, i16x32>(v)
    };
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(target_feature = "avx512bw")))]
    // SAFETY: the caller guarantees `i + 32 <= s.len()`: both unaligned 16-byte loads stay inside `s`; AVX2 is in
    // the build; without AVX-512 `i16x32` is `repr(C)` of two `i16x16` (each one `__m256i`), 64 bytes of i16
    // lanes in order, as `[__m256i; 2]` is.
    return unsafe {
        use core::arch::x86_64::*;
        let p = s.as_ptr().add(i);
        let lo = _mm256_cvtepu8_epi16(_mm_loadu_si128(p.cast()));
        let hi = _mm256_cvtepu8_epi16(_mm_loadu_si128(p.add(16).cast()));
        std::mem::transmute::<[__m256i; 2], i16x32>([lo, hi])
    };
    #[allow(unreachable_code)]
    {
        // SAFETY: the caller guarantees `i + 32 <= s.len()`, so the 32 bytes from `i` are inside `s`; `[u8; 32]`
        // has alignment 1.
        let a: &[u8; L] = unsafe { &*s.as_ptr().add(i).cast::<[u8; L]>() };
        i16x32::new(std::array::from_fn(|k| i16::from(a[k])))
    }
}

#[inline(always)]
fn ld16(s: &[i16], i: usize) -> i16x32 {
    let a: [i16; L] = s[i..i + L].try_into().expect("32 i16");
    i16x32::new(a)
}

/// The kernel as splatted vectors (at most 32 taps are specialised; longer kernels never fit i16).
#[inline(always)]
fn splat_all(k: &[i16]) -> [i16x32; 32] {
    let mut kv = [i16x32::ZERO; 32];
    for (d, &v) in kv.iter_mut().zip(k) {
        *d = i16x32::splat(v);
    }
    kv
}

#[inline(always)]
fn vpass_wide_n<const N: usize>(k: &[i16], sym: Symmetry, lines: &[&[u8]], out: &mut [i16]) {
    let k = engine::fixed::<_, N>(k);
    let lines = engine::fixed::<_, N>(lines);
    let kv = splat_all(k);
    let kv = engine::fixed::<_, N>(&kv[..k.len()]);
    for x in (0..out.len()).step_by(L) {
        let s = fold(kv, sym, i16x32::ZERO, |j| ld8(lines[j], x));
        out[x..x + L].copy_from_slice(&s.to_array());
    }
}

#[inline(always)]
fn hpass_wide_n<const N: usize>(
    k: &[i16],
    sym: Symmetry,
    (delta, post): (i16, Option<(f32, f32)>),
    t: &[i16],
    out: &mut [MaybeUninit<i16>],
) {
    let k = engine::fixed::<_, N>(k);
    let kv = splat_all(k);
    let kv = engine::fixed::<_, N>(&kv[..k.len()]);
    for x in (0..out.len()).step_by(L) {
        let s = fold(kv, sym, i16x32::splat(delta), |i| ld16(t, x + i)).to_array();
        match post {
            None => put(out, x, s),
            Some((sc, de)) => put(out, x, s.map(|v| scale_round(i64::from(v), sc, de))),
        }
    }
}

/// A kernel fixed at compile time: products by ±1 and 2 become adds, subtractions and shifts.
trait Taps {
    /// As the horizontal kernel of [`pair_taps`]: whether it runs across first ([`pair_vec_across`]).
    const ACROSS_FIRST: bool = false;
    /// `Σ k[i]·at(i)`, folded by the kernel's symmetry.
    fn apply(at: impl Fn(usize) -> i16x32) -> i16x32;
}

/// `c·v` for a constant `c`.
#[inline(always)]
fn mulc<const C: i16>(v: i16x32) -> i16x32 {
    match C {
        1 => v,
        -1 => i16x32::ZERO - v,
        2 => v + v,
        _ => v * i16x32::splat(C),
    }
}

/// `[A, B, A]`.
struct Sym3<const A: i16, const B: i16>;
impl<const A: i16, const B: i16> Taps for Sym3<A, B> {
    #[inline(always)]
    fn apply(at: impl Fn(usize) -> i16x32) -> i16x32 {
        mulc::<B>(at(1)) + mulc::<A>(at(0) + at(2))
    }
}

/// `[−A, 0, A]`.
struct Anti3<const A: i16>;
impl<const A: i16> Taps for Anti3<A> {
    const ACROSS_FIRST: bool = true;
    #[inline(always)]
    fn apply(at: impl Fn(usize) -> i16x32) -> i16x32 {
        mulc::<A>(at(2) - at(0))
    }
}

/// `[A, B, C, B, A]`.
struct Sym5<const A: i16, const B: i16, const C: i16>;
impl<const A: i16, const B: i16, const C: i16> Taps for Sym5<A, B, C> {
    #[inline(always)]
    fn apply(at: impl Fn(usize) -> i16x32) -> i16x32 {
        mulc::<C>(at(2)) + mulc::<B>(at(1) + at(3)) + mulc::<A>(at(0) + at(4))
    }
}

/// `[−A, −B, 0, B, A]`.
struct Anti5<const A: i16, const B: i16>;
impl<const A: i16, const B: i16> Taps for Anti5<A, B> {
    #[inline(always)]
    fn apply(at: impl Fn(usize) -> i16x32) -> i16x32 {
        mulc::<B>(at(3) - at(1)) + mulc::<A>(at(4) - at(0))
    }
}

/// Calls `$f::<Taps>($args)` for the Sobel (ksize 1, 3, 5) and Scharr kernels, else evaluates `$other`.
macro_rules! with_taps {
    ($k:expr, $f:ident, ($($arg:expr),*), $other:expr) => {
        match $k {
            [1, 2, 1] => $f::<Sym3<1, 2>, 3>($($arg),*),
            [3, 10, 3] => $f::<Sym3<3, 10>, 3>($($arg),*),
            [1, -2, 1] => $f::<Sym3<1, -2>, 3>($($arg),*),
            [-1, 0, 1] => $f::<Anti3<1>, 3>($($arg),*),
            [1, 4, 6, 4, 1] => $f::<Sym5<1, 4, 6>, 5>($($arg),*),
            [-1, -2, 0, 2, 1] => $f::<Anti5<1, 2>, 5>($($arg),*),
            [1, 0, -2, 0, 1] => $f::<Sym5<1, 0, -2>, 5>($($arg),*),
            _ => $other,
        }
    };
}

/// Vertical pass over whole lanes with a constant kernel.
#[inline(never)]
fn vpass_taps<K: Taps, const N: usize>(lines: &[&[u8]], out: &mut [i16]) {
    let n = out.len();
    let lines: [&[u8]; N] = std::array::from_fn(|j| &lines[j][..n]);
    for (c, o) in out.chunks_exact_mut(L).enumerate() {
        let s = K::apply(|j| ld8(lines[j], c * L));
        o.copy_from_slice(&s.to_array());
    }
}

/// Vertical pass: wide part, then scalar tail.
fn vpass(k: &[i16], sym: Symmetry, lines: &[&[u8]], out: &mut [i16]) {
    let done = if k.len() <= 32 { out.len() / L * L } else { 0 };
    if done > 0 {
        let o = &mut out[..done];
        with_taps!(k, vpass_taps, (lines, o), engine::specialize!(vpass_wide_n, k, sym, lines, o));
    }
    for x in done..out.len() {
        out[x] = fold(k, sym, 0, |j| i16::from(lines[j][x]));
    }
}

/// Horizontal pass over whole lanes with a constant kernel, without `post`.
#[inline(never)]
fn hpass_taps<K: Taps, const N: usize>(delta: i16, t: &[i16], out: &mut [MaybeUninit<i16>]) {
    if delta == 0 {
        hpass_taps_d::<K, N, false>(0, t, out);
    } else {
        hpass_taps_d::<K, N, true>(delta, t, out);
    }
}

/// [`hpass_taps`] with the delta add compiled in (`D`) or out (the common delta 0).
#[inline(always)]
fn hpass_taps_d<K: Taps, const N: usize, const D: bool>(delta: i16, t: &[i16], out: &mut [MaybeUninit<i16>]) {
    let dv = i16x32::splat(delta);
    let n = out.len();
    if n < L {
        return;
    }
    let taps: [&[i16]; N] = std::array::from_fn(|i| &t[i..i + n]);
    // Vector starts: 0, then the run aligned to the output's cache lines, then one vector ending at `n`
    // (overlaps recompute equal values). Aligned stores never split a line.
    let end = n - L;
    let head = crate::simd::to_line(out.as_ptr() as usize, 2);
    let mut x = 0;
    loop {
        let mut s = K::apply(|i| ld16(taps[i], x));
        if D {
            s += dv;
        }
        put_vec(out, x, s);
        if x == end {
            break;
        }
        x = if x < head { head } else { x + L }.min(end);
    }
}

/// Horizontal pass (`t` padded by the kernel reach): wide part, then scalar tail.
fn hpass(k: &[i16], sym: Symmetry, delta: i16, post: Option<(f32, f32)>, t: &[i16], out: &mut [MaybeUninit<i16>]) {
    let done = if k.len() <= 32 { out.len() / L * L } else { 0 };
    if done > 0 {
        let o = &mut out[..done];
        match post {
            None => {
                with_taps!(k, hpass_taps, (delta, t, o), engine::specialize!(hpass_wide_n, k, sym, (delta, post), t, o))
            }
            Some(_) => engine::specialize!(hpass_wide_n, k, sym, (delta, post), t, o),
        }
    }
    for x in done..out.len() {
        let v = fold(k, sym, delta, |i| t[x + i]);
        out[x] = MaybeUninit::new(match post {
            None => v,
            Some((sc, de)) => scale_round(i64::from(v), sc, de),
        });
    }
}

/// What the scalar border columns of [`pair_taps`] need: both kernels, their reach and the border.
pub(super) struct Edge<'a> {
    kx: &'a [i16],
    ky: &'a [i16],
    sx: Symmetry,
    sy: Symmetry,
    /// Horizontal reach left of the anchor.
    lo: usize,
    border: Border,
    /// The vertical pass of an all-`cval` column (a constant border column).
    vconst: i16,
    delta: i16,
    /// The source columns of the `lo` border columns left of the row and the `hi` right of it (`None`: constant).
    left: [Option<usize>; 2],
    right: [Option<usize>; 2],
}

impl<'a> Edge<'a> {
    /// The edge description of a `w` wide image (taps of at most 5, i.e. `lo`, `hi` ≤ 2).
    #[allow(clippy::too_many_arguments)]
    fn new(kx: &'a [i16], ky: &'a [i16], border: Border, vconst: i16, delta: i16, w: usize) -> Self {
        let lo = kx.len() / 2;
        Edge {
            kx,
            ky,
            sx: symmetry(kx),
            sy: symmetry(ky),
            lo,
            border,
            vconst,
            delta,
            // (An empty image has no border columns; `Border::index` wants a non-empty row.)
            left: std::array::from_fn(|k| (w > 0).then(|| border.index(k as isize - lo as isize, w)).flatten()),
            right: std::array::from_fn(|k| (w > 0).then(|| border.index((w + k) as isize, w)).flatten()),
        }
    }

    /// Output `x` of the row whose source lines are `lines` (`ky.len()` of them), border columns included.
    #[inline]
    fn px(&self, lines: &[&[u8]], x: usize, w: usize) -> i16 {
        fold(self.kx, self.sx, self.delta, |i| {
            let c = x as isize + i as isize - self.lo as isize;
            self.border.index(c, w).map_or(self.vconst, |c| fold(self.ky, self.sy, 0, |j| i16::from(lines[j][c])))
        })
    }
}

/// One output row, or two (see [`vfirst::run_pairs`]), with both passes in registers.
type Pair = fn(&Edge<'_>, &[&[u8]], &mut [MaybeUninit<i16>], Option<&mut [MaybeUninit<i16>]>);

/// Both passes of constant kernels over one or two output rows, without an intermediate row.
///
/// Each output vector is `KX` over `NX` shifted vertical sums, each `KY` over the source lines at that shift
/// (for `KX = [−1, 0, 1]` the other way round: `KY` over each line's horizontal difference, [`pair_vec_across`]),
/// so source loads and output stores interleave in one loop and nothing else touches memory. The shifted loads of the
/// same lines hit L1; the second row of a pair shares the loads of the `NY − 1` lines it has in common with the
/// first. The first `lo` and last `hi` columns come from one vector each ([`edges`]); rows narrower than one vector
/// plus the reach go through the scalar [`Edge::px`]. The output stores start on a cache line where the row allows.
#[inline(never)]
fn pair_taps<KY: Taps, const NY: usize, KX: Taps, const NX: usize>(
    e: &Edge<'_>,
    lines: &[&[u8]],
    o0: &mut [MaybeUninit<i16>],
    o1: Option<&mut [MaybeUninit<i16>]>,
) {
    let w = o0.len();
    let (lo, hi) = (NX / 2, NX - 1 - NX / 2);
    let mut o1 = o1;
    let two = o1.is_some();
    let last = w.saturating_sub(hi).max(lo.min(w));
    // Rows narrower than one vector plus the reach: all scalar.
    if w < lo + hi + L {
        for (o, l) in std::iter::once((&mut *o0, lines)).chain(o1.as_deref_mut().map(|o| (o, &lines[1..]))) {
            for x in 0..w {
                o[x] = MaybeUninit::new(e.px(l, x, w));
            }
        }
        return;
    }
    // Up to 6 source lines (5 taps and the pair's extra line), each cut to the row width.
    let all: [&[u8]; 6] = std::array::from_fn(|j| &lines[j.min(lines.len() - 1)][..w]);
    // Vector starts: `lo`, then the cache-line-aligned run, then one vector ending at `last` (overlaps allowed).
    let end = last - L;
    let head = lo + crate::simd::to_line(o0.as_ptr() as usize + 2 * lo, 2);
    // `ROWS_AHEAD` lines past the newest line of this step, a line being `step` bytes on from the one before it:
    // the image stride inside the image; at a border row the guess may point elsewhere, which a hint tolerates.
    let newest = all[NY - 1 + usize::from(two)];
    let step = (newest.as_ptr() as usize).wrapping_sub(all[NY - 2 + usize::from(two)].as_ptr() as usize);
    let ahead = newest.as_ptr().wrapping_add(step.wrapping_mul(ROWS_AHEAD));
    macro_rules! run {
        ($two:literal, $d:literal) => {{
            let dv = i16x32::splat(e.delta);
            let mut x = lo;
            loop {
                // The lines this pair is first to read (the others were read by the row pair above), and into L2
                // the two that the pair after next will be first to read.
                prefetch(all[NY - 1], x + AHEAD);
                if $two {
                    prefetch(all[NY], x + AHEAD);
                }
                crate::simd::prefetch::<{ crate::simd::HINT_T1 }>(ahead.wrapping_add(x));
                crate::simd::prefetch::<{ crate::simd::HINT_T1 }>(ahead.wrapping_add(step).wrapping_add(x));
                let (s0, s1) = if KX::ACROSS_FIRST {
                    pair_vec_across::<KY, NY, KX, NX, $two, $d>(&all, x, dv)
                } else {
                    pair_vec::<KY, NY, KX, NX, $two, $d>(&all, x, dv)
                };
                put_vec(o0, x, s0);
                if let Some(o1) = o1.as_deref_mut() {
                    put_vec(o1, x, s1);
                }
                if x == end {
                    break;
                }
                x = if x < head { head } else { x + L }.min(end);
            }
        }};
    }
    match (two, e.delta != 0) {
        (true, false) => run!(true, false),
        (true, true) => run!(true, true),
        (false, false) => run!(false, false),
        (false, true) => run!(false, true),
    }
    // The border columns last: the vector loop has brought their source lines into L1 (done first, the first
    // column of each new line waited for memory with nothing else in flight).
    let a: [&[u8]; NY] = std::array::from_fn(|j| all[j]);
    edges::<KY, NY, KX, NX>(e, &a, o0);
    if let Some(o1) = o1 {
        edges::<KY, NY, KX, NX>(e, &std::array::from_fn(|j| all[j + 1]), o1);
    }
}

/// The `lo` left and `hi` right border outputs of a row at least `32 + lo + hi` wide, as one vector each: the
/// vertical sums of the first (last) 32 columns with the border columns next to them, then `KX` across.
#[inline(always)]
fn edges<KY: Taps, const NY: usize, KX: Taps, const NX: usize>(
    e: &Edge<'_>,
    a: &[&[u8]; NY],
    o: &mut [MaybeUninit<i16>],
) {
    let (w, lo, hi) = (o.len(), NX / 2, NX - 1 - NX / 2);
    let dv = i16x32::splat(e.delta);
    // t[lo + c] = V(c) for c < 32; t[k] for k < lo: the border column k − lo.
    let mut t = [0i16; 2 * L];
    t[lo..lo + L].copy_from_slice(&vsum::<KY, NY>(a, 0).to_array());
    for k in 0..lo {
        t[k] = e.left[k].map_or(e.vconst, |c| t[lo + c]);
    }
    let r = (KX::apply(|i| ld16(&t, i)) + dv).to_array();
    for x in 0..lo {
        o[x] = MaybeUninit::new(r[x]);
    }
    // t[m] = V(w − 32 + m) for m < 32; t[32 + k] for k < hi: the border column w + k.
    let mut t = [0i16; 2 * L];
    t[..L].copy_from_slice(&vsum::<KY, NY>(a, w - L).to_array());
    for k in 0..hi {
        t[L + k] = e.right[k].map_or(e.vconst, |c| t[c + L - w]);
    }
    let r = (KX::apply(|i| ld16(&t, i)) + dv).to_array();
    for k in 0..hi {
        o[w - hi + k] = MaybeUninit::new(r[L - hi - lo + k]);
    }
}

/// Output vector `x` of the row from `l[..NY]` and, when `TWO`, of the row from `l[1..=NY]` (each source line
/// loaded once per shift; a tap of weight 0 leaves its loads dead), plus `dv` when `D`.
#[inline(always)]
fn pair_vec<KY: Taps, const NY: usize, KX: Taps, const NX: usize, const TWO: bool, const D: bool>(
    l: &[&[u8]; 6],
    x: usize,
    dv: i16x32,
) -> (i16x32, i16x32) {
    let mut r0 = [i16x32::ZERO; NX];
    let mut r1 = [i16x32::ZERO; NX];
    for i in 0..NX {
        let xi = x + i - NX / 2;
        let mut v = [i16x32::ZERO; 6];
        for (j, v) in v.iter_mut().enumerate().take(NY + usize::from(TWO)) {
            // SAFETY: `pair_taps` calls with `NX/2 <= x <= end = w − hi − 32` (`hi = NX − 1 − NX/2`) and every
            // line of `l` cut to exactly `w`, so `0 <= xi` and `xi + 32 <= end + hi + 32 = w`.
            *v = unsafe { ld8_in(l[j], xi) };
        }
        r0[i] = KY::apply(|j| v[j]);
        if TWO {
            r1[i] = KY::apply(|j| v[j + 1]);
        }
    }
    let (s0, s1) = (KX::apply(|i| r0[i]), KX::apply(|i| r1[i]));
    if D { (s0 + dv, s1 + dv) } else { (s0, s1) }
}

/// [`pair_vec`] with the passes the other way round, for `KX = [−1, 0, 1]` (the `dx` Sobel and Scharr of ksize 3):
/// `KX` along each source line (one subtraction of two shifted loads), then `KY` down the results, so that `KY`
/// is applied once a row instead of at each of `KX`'s two shifts. The same integer sums (every partial sum of
/// either order fits i16: the caller's bound), so the same outputs. On the Zen 1 machine at 1920×1080 (one pass,
/// interleaved, 11 rounds of 201-run medians, one thread) Scharr went 0.874 → 0.795 ms and Sobel 0.753 → 0.696 ms,
/// faster in 11 of 11 rounds each. Across first measured slower for the other kernels tried (Sobel dx 5 equal;
/// dy 5, dxx 3 and 5, dyy 3 26–40 % slower), which stay down first.
#[inline(always)]
fn pair_vec_across<KY: Taps, const NY: usize, KX: Taps, const NX: usize, const TWO: bool, const D: bool>(
    l: &[&[u8]; 6],
    x: usize,
    dv: i16x32,
) -> (i16x32, i16x32) {
    let mut h = [i16x32::ZERO; 6];
    for (j, h) in h.iter_mut().enumerate().take(NY + usize::from(TWO)) {
        // SAFETY: as in `pair_vec`: `NX/2 <= x <= w − hi − 32` and the lines are `w` long, so the shifted loads
        // `x + i − NX/2` for `i < NX` stay inside the line.
        *h = KX::apply(|i| unsafe { ld8_in(l[j], x + i - NX / 2) });
    }
    let s0 = KY::apply(|j| h[j]);
    let s1 = if TWO { KY::apply(|j| h[j + 1]) } else { i16x32::ZERO };
    if D { (s0 + dv, s1 + dv) } else { (s0, s1) }
}

/// `KY` over the source lines `l` at column `x`.
#[inline(always)]
fn vsum<KY: Taps, const NY: usize>(l: &[&[u8]; NY], x: usize) -> i16x32 {
    KY::apply(|j| ld8(l[j], x))
}

/// Writes `v` to `o[x..x + 32]` as one 64-byte store (element-wise writes of `to_array()` became two 32-byte
/// stores, which cost this memory-bound loop ~3 %, measured).
#[inline(always)]
fn put_vec(o: &mut [MaybeUninit<i16>], x: usize, v: i16x32) {
    let o: &mut [MaybeUninit<i16>; L] = (&mut o[x..x + L]).try_into().expect("32 lanes");
    // SAFETY: `o` is exactly 32 `MaybeUninit<i16>` (64 bytes, checked above), `i16x32` is 64 bytes of plain
    // i16 data, and `write_unaligned` needs no alignment; writing initialises every element.
    unsafe { o.as_mut_ptr().cast::<i16x32>().write_unaligned(v) };
}

/// How far ahead along a source line the row-pair loops ask for data: 256 bytes (4 cache lines, 8 vectors).
/// The hardware prefetchers leave the two lines each row pair is first to read late: on the Zen 1 machine
/// (interleaved runs, 11 rounds of 201-run medians, 1920×1080) prefetching them 256 bytes ahead made the one-pass
/// Sobel 0.880 → 0.786 ms and Scharr 0.947 → 0.850 ms (faster in 8 and 10 of 11 rounds); 128 bytes gained half
/// of that, 384–1024 bytes the same as 256. At 640×480 (two passes, L2-resident) the change is within noise.
const AHEAD: usize = 256;

/// How many lines past the newest line of a row pair the one-pass loop asks L2 for (the lines of the pair after
/// next). On the Zen 1 machine, on top of [`AHEAD`] (interleaved, 11 rounds of 201-run medians, 1920×1080, one
/// thread): Sobel 0.868 → 0.796 ms and Scharr 0.951 → 0.901 ms, faster in 10 of 11 rounds each; 1 or 4 lines gave
/// the same within noise.
const ROWS_AHEAD: usize = 2;

/// [`simd::prefetch`](crate::simd::prefetch) into L1 for `s[at]`, which may lie past the end of `s`
/// (`wrapping_add` forms the address without the in-bounds requirement of `add`).
#[inline(always)]
fn prefetch(s: &[u8], at: usize) {
    crate::simd::prefetch::<{ crate::simd::HINT_T0 }>(s.as_ptr().wrapping_add(at));
}

/// The fused pair kernel when both kernels are among the constant Sobel/Scharr taps (equal lengths, as Sobel and
/// Scharr always build them).
fn pick(ky: &[i16], kx: &[i16]) -> Option<Pair> {
    fn x3<KY: Taps>(kx: &[i16]) -> Option<Pair> {
        Some(match kx {
            [1, 2, 1] => pair_taps::<KY, 3, Sym3<1, 2>, 3>,
            [3, 10, 3] => pair_taps::<KY, 3, Sym3<3, 10>, 3>,
            [1, -2, 1] => pair_taps::<KY, 3, Sym3<1, -2>, 3>,
            [-1, 0, 1] => pair_taps::<KY, 3, Anti3<1>, 3>,
            _ => return None,
        })
    }
    fn x5<KY: Taps>(kx: &[i16]) -> Option<Pair> {
        Some(match kx {
            [1, 4, 6, 4, 1] => pair_taps::<KY, 5, Sym5<1, 4, 6>, 5>,
            [-1, -2, 0, 2, 1] => pair_taps::<KY, 5, Anti5<1, 2>, 5>,
            [1, 0, -2, 0, 1] => pair_taps::<KY, 5, Sym5<1, 0, -2>, 5>,
            _ => return None,
        })
    }
    match ky {
        [1, 2, 1] => x3::<Sym3<1, 2>>(kx),
        [3, 10, 3] => x3::<Sym3<3, 10>>(kx),
        [1, -2, 1] => x3::<Sym3<1, -2>>(kx),
        [-1, 0, 1] => x3::<Anti3<1>>(kx),
        [1, 4, 6, 4, 1] => x5::<Sym5<1, 4, 6>>(kx),
        [-1, -2, 0, 2, 1] => x5::<Anti5<1, 2>>(kx),
        [1, 0, -2, 0, 1] => x5::<Sym5<1, 0, -2>>(kx),
        _ => None,
    }
}

/// A vertical pass over whole lanes of two rows, the second sharing the first's common line loads.
type VPass2 = fn(&[&[u8]], &mut [i16], Option<&mut [i16]>);
/// A horizontal pass over whole lanes, without `post`.
type HPass = fn(i16, &[i16], &mut [MaybeUninit<i16>]);

/// Vertical pass over whole lanes of one or two rows with a constant kernel: the second row shares the loads of
/// the `N − 1` source lines the two have in common.
#[inline(never)]
fn vpass2_taps<K: Taps, const N: usize>(lines: &[&[u8]], o0: &mut [i16], o1: Option<&mut [i16]>) {
    let n = o0.len();
    let a: [&[u8]; N] = std::array::from_fn(|j| &lines[j][..n]);
    match o1 {
        Some(o1) => {
            let last = &lines[N][..n];
            let o1 = &mut o1[..n];
            let at1 = |j: usize, x: usize| if j + 1 < N { ld8(a[j + 1], x) } else { ld8(last, x) };
            for (c, (p, q)) in o0.chunks_exact_mut(L).zip(o1.chunks_exact_mut(L)).enumerate() {
                prefetch(a[N - 1], c * L + AHEAD);
                prefetch(last, c * L + AHEAD);
                let s0 = K::apply(|j| ld8(a[j], c * L));
                let s1 = K::apply(|j| at1(j, c * L));
                p.copy_from_slice(&s0.to_array());
                q.copy_from_slice(&s1.to_array());
            }
        }
        None => {
            for (c, p) in o0.chunks_exact_mut(L).enumerate() {
                p.copy_from_slice(&K::apply(|j| ld8(a[j], c * L)).to_array());
            }
        }
    }
}

/// [`vpass2_taps`] for `[A, B, A]` with the products as multiplies (`vpmullw`): the constants are hidden from the
/// optimizer, which would otherwise expand `3·v` and `10·v` into shift-and-add chains (five vector ops a row where
/// the multiplies take two) on the two ports that also widen the loads.
#[inline(never)]
fn vpass2_sym3_mul<const A: i16, const B: i16>(lines: &[&[u8]], o0: &mut [i16], o1: Option<&mut [i16]>) {
    let n = o0.len();
    let (ka, kb) = (std::hint::black_box(i16x32::splat(A)), std::hint::black_box(i16x32::splat(B)));
    let a: [&[u8]; 3] = std::array::from_fn(|j| &lines[j][..n]);
    match o1 {
        Some(o1) => {
            let d = &lines[3][..n];
            let o1 = &mut o1[..n];
            for (c, (p, q)) in o0.chunks_exact_mut(L).zip(o1.chunks_exact_mut(L)).enumerate() {
                let x = c * L;
                prefetch(a[2], x + AHEAD);
                prefetch(d, x + AHEAD);
                let (r0, r1, r2, r3) = (ld8(a[0], x), ld8(a[1], x), ld8(a[2], x), ld8(d, x));
                p.copy_from_slice(&((r0 + r2) * ka + r1 * kb).to_array());
                q.copy_from_slice(&((r1 + r3) * ka + r2 * kb).to_array());
            }
        }
        None => {
            for (c, p) in o0.chunks_exact_mut(L).enumerate() {
                let x = c * L;
                p.copy_from_slice(&((ld8(a[0], x) + ld8(a[2], x)) * ka + ld8(a[1], x) * kb).to_array());
            }
        }
    }
}

/// The two-pass kernels (vertical pass of a row pair into intermediate rows, then the horizontal pass of each)
/// when both kernels are among the constant Sobel/Scharr taps.
fn pick_two_pass(ky: &[i16], kx: &[i16]) -> Option<(VPass2, HPass)> {
    macro_rules! taps_fn {
        ($k:expr, $f:ident, $t:ty) => {{
            let f: $t = match $k {
                [1, 2, 1] => $f::<Sym3<1, 2>, 3>,
                [3, 10, 3] => $f::<Sym3<3, 10>, 3>,
                [1, -2, 1] => $f::<Sym3<1, -2>, 3>,
                [-1, 0, 1] => $f::<Anti3<1>, 3>,
                [1, 4, 6, 4, 1] => $f::<Sym5<1, 4, 6>, 5>,
                [-1, -2, 0, 2, 1] => $f::<Anti5<1, 2>, 5>,
                [1, 0, -2, 0, 1] => $f::<Sym5<1, 0, -2>, 5>,
                _ => return None,
            };
            f
        }};
    }
    let v: VPass2 = match ky {
        [3, 10, 3] => vpass2_sym3_mul::<3, 10>,
        _ => taps_fn!(ky, vpass2_taps, VPass2),
    };
    Some((v, taps_fn!(kx, hpass_taps, HPass)))
}

/// Images of at least this many pixels take the one-pass [`pair_taps`], smaller ones the two-pass kernels.
/// Measured (medians of interleaved runs, native builds): at 1920×1080, where input and output (3 bytes a pixel)
/// stream through L3, one pass is 13 % faster for Sobel and Scharr on the AVX-512 Intel machine and 10–15 % faster
/// for Sobel (Scharr equal) on the AVX2 Zen 1; at 640×480 one pass equals two passes for Sobel on the Intel
/// machine but is 20–25 % slower on Zen 1, and 7–9 % slower for Scharr on the Intel machine (its vertical taps are
/// multiplies that one pass repeats per horizontal shift) and ~30 % slower on Zen 1. The cut sits where 3 bytes a
/// pixel pass the Intel machine's 2 MB L2 with margin.
const ONE_PASS_MIN_PIXELS: usize = 1 << 20;

/// Whether an image of `pixels` pixels takes the one-pass kernels. AVX2 builds for CPUs with VAES and without
/// AVX-512 (`-C target-cpu=native` on AMD Zen 3 and later, whose 256-bit units are full width, unlike Zen 1's)
/// take them at every size: on the Zen 3 machine, with the unchecked loads of [`pair_vec`], one pass was 8 % faster
/// than two for the 640×480 Sobel and 2 % for Scharr, and 19 % / 7 % at 1080p (interleaved A/B, 12 rounds of
/// 41-run medians: Sobel 0.0345 against 0.0376 ms, 0.193 against 0.238 ms; Scharr 0.0376 against 0.0382 ms,
/// 0.221 against 0.239 ms). Other builds cut at [`ONE_PASS_MIN_PIXELS`].
pub(crate) fn one_pass_for(pixels: usize) -> bool {
    cfg!(all(target_feature = "vaes", not(target_feature = "avx512bw"))) || pixels >= ONE_PASS_MIN_PIXELS
}

/// `u8 → i16` separable filter with i16 kernels whose every partial sum fits i16 (checked by the caller);
/// `one_pass` picks the one-pass kernels for constant Sobel/Scharr pairs (the callers pass [`one_pass_for`]).
pub(crate) fn filter_u8_i16(
    src: ImageView<'_, u8>,
    kx: &[i16],
    ky: &[i16],
    delta: i16,
    post: Option<(f32, f32)>,
    border: Border,
    one_pass: bool,
) -> Image<i16> {
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value().round_ties_even().clamp(0.0, 255.0) as u8;
    let vconst = fold(ky, sy, 0, |_| i16::from(cval));
    let w = src.width();
    if let (None, Some(pair), true) = (post, pick(ky, kx), one_pass) {
        let e = Edge::new(kx, ky, border, vconst, delta, w);
        return vfirst::run_pairs(src, ky.len(), border, cval, |lines: &[&[u8]], o0, o1| pair(&e, lines, o0, o1));
    }
    if let (None, Some((vp, hp))) = (post, pick_two_pass(ky, kx)) {
        return vfirst::run_pairs_two_pass(
            src,
            ky.len(),
            lo,
            hi,
            border,
            cval,
            vconst,
            |lines: &[&[u8]], o0: &mut [i16], mut o1: Option<&mut [i16]>| {
                let n = o0.len();
                let done = n / L * L;
                vp(lines, &mut o0[..done], o1.as_deref_mut().map(|o| &mut o[..done]));
                for x in done..n {
                    o0[x] = fold(ky, sy, 0, |j| i16::from(lines[j][x]));
                    if let Some(o1) = o1.as_deref_mut() {
                        o1[x] = fold(ky, sy, 0, |j| i16::from(lines[j + 1][x]));
                    }
                }
            },
            |t: &[i16], out: &mut [MaybeUninit<i16>]| {
                let done = out.len() / L * L;
                hp(delta, t, &mut out[..done]);
                for x in done..out.len() {
                    out[x] = MaybeUninit::new(fold(kx, sx, delta, |i| t[x + i]));
                }
            },
        );
    }
    vfirst::run(
        src,
        ky.len(),
        lo,
        hi,
        border,
        cval,
        vconst,
        |lines: &[&[u8]], out: &mut [i16]| vpass(ky, sy, lines, out),
        |t: &[i16], out: &mut [MaybeUninit<i16>]| hpass(kx, sx, delta, post, t, out),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::SimdLevel;
    use crate::test_util::noise;

    #[test]
    fn one_pass_and_two_pass_equal_the_scalar_oracle() {
        // Tolerance: exact (integer sums that fit i16 in either order). Both paths for every constant
        // Sobel/Scharr pair the one-pass kernels specialise, on small images (which take the two-pass kernels in
        // use): widths 0..=3·32+5 (the scalar rows narrower than one vector plus the reach, tails, overlapping
        // last vectors), heights 1..=5 (odd row pairs), an offset strided view, every border, delta 0 and not.
        let pairs: [(&[i64], &[i64]); 7] = [
            (&[-1, 0, 1], &[1, 2, 1]),
            (&[1, 2, 1], &[-1, 0, 1]),
            (&[-1, 0, 1], &[3, 10, 3]),
            (&[3, 10, 3], &[-1, 0, 1]),
            (&[1, -2, 1], &[1, 2, 1]),
            (&[-1, -2, 0, 2, 1], &[1, 4, 6, 4, 1]),
            (&[1, 4, 6, 4, 1], &[1, 0, -2, 0, 1]),
        ];
        let borders = [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(250.0)];
        for (kx, ky) in pairs {
            let (kx16, ky16): (Vec<i16>, Vec<i16>) =
                (kx.iter().map(|&v| v as i16).collect(), ky.iter().map(|&v| v as i16).collect());
            assert!(pick(&ky16, &kx16).is_some(), "{kx:?} {ky:?} has a one-pass kernel");
            for w in 0..=3 * L + 5 {
                for h in 1..=5 {
                    let stride = w + 3;
                    let buf = noise(stride * h + 1, (w * 7 + h) as u64);
                    let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
                    for border in borders {
                        for delta in [0i16, -3] {
                            let want = super::super::deriv_int::filter_u8_i16(
                                SimdLevel::Scalar,
                                v,
                                kx,
                                ky,
                                i64::from(delta),
                                None,
                                border,
                            );
                            for one_pass in [false, true] {
                                let got = filter_u8_i16(v, &kx16, &ky16, delta, None, border, one_pass);
                                assert_eq!(got, want, "{kx:?} {ky:?} {w}×{h} {border:?} δ {delta} one {one_pass}");
                            }
                        }
                    }
                }
            }
        }
    }
}
