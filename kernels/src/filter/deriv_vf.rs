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
//! Sobel/Scharr taps (`post` absent) the passes are picked once per image and two output rows are computed a step
//! ([`super::vfirst::run_pairs`]), so their vertical passes share the loads of the source lines they have in common.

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
    let taps: [&[i16]; N] = std::array::from_fn(|i| &t[i..i + n]);
    for (c, o) in out.chunks_exact_mut(L).enumerate() {
        let mut s = K::apply(|i| ld16(taps[i], c * L));
        if D {
            s += dv;
        }
        // One vector store (`copy_from_slice` or `array::map` here became calls to memcpy / map).
        let o: &mut [MaybeUninit<i16>; L] = o.try_into().expect("32 lanes");
        for (d, v) in o.iter_mut().zip(s.to_array()) {
            d.write(v);
        }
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

/// A vertical pass over whole lanes of two rows (see [`vfirst::run_pairs`]).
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

/// Picks the specialised two-row vertical pass and one-row horizontal pass once per image, when both kernels are
/// among the constant Sobel/Scharr taps.
fn pick(ky: &[i16], kx: &[i16]) -> Option<(VPass2, HPass)> {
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
    Some((taps_fn!(ky, vpass2_taps, VPass2), taps_fn!(kx, hpass_taps, HPass)))
}

/// `u8 → i16` separable filter with i16 kernels whose every partial sum fits i16 (checked by the caller).
pub(crate) fn filter_u8_i16(
    src: ImageView<'_, u8>,
    kx: &[i16],
    ky: &[i16],
    delta: i16,
    post: Option<(f32, f32)>,
    border: Border,
) -> Image<i16> {
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value().round_ties_even().clamp(0.0, 255.0) as u8;
    let vconst = fold(ky, sy, 0, |_| i16::from(cval));
    if let (None, Some((vp, hp))) = (post, pick(ky, kx)) {
        return vfirst::run_pairs(
            src,
            ky.len(),
            lo,
            hi,
            border,
            cval,
            vconst,
            |lines: &[&[u8]], o0: &mut [i16], mut o1: Option<&mut [i16]>| {
                let (n, ky_len) = (o0.len(), ky.len());
                let done = n / L * L;
                vp(lines, &mut o0[..done], o1.as_deref_mut().map(|o| &mut o[..done]));
                for x in done..n {
                    o0[x] = fold(ky, sy, 0, |j| i16::from(lines[j][x]));
                    if let Some(o1) = o1.as_deref_mut() {
                        o1[x] = fold(ky, sy, 0, |j| i16::from(lines[j + 1][x]));
                    }
                }
                debug_assert!(lines.len() == ky_len + usize::from(o1.is_some()));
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
