//! The fast path of the bit-exact u8 Gaussian: vertical first, 32 lanes (AVX-512 u16x32, then u16x32, u32x16 or,
//! on FMA builds, f32x16).
//!
//! ```text
//! qx, qy = the error-diffused 8-bit kernels (Σ = 256 each, see gauss_fixed);  gx, gy = their largest power-of-two
//! common factors, t = log2(gx·gy), s = 16 − t, rx = qx/gx, ry = qy/gy
//! V[x]   = Σ_j ry[j]·src_{y+j−c}[x]            (u16: ≤ 255·256)
//! S[x]   = Σ_i rx[i]·V[x+i−c]                   (u16 when t ≥ 8, else u32, or f32 on FMA builds)
//! dst    = (S + 2^(s−1)) >> s
//! ```
//!
//! Exactness: OpenCV computes `(Σ_j qy[j]·Σ_i qx[i]·p + 2^15) >> 16`; that double sum is `gx·gy·S` exactly, and
//! `(2^t·S + 2^15) >> 16 = (S + 2^(s−1)) >> s`. With `t ≥ 8` (every 3×3 and 5×5 Gaussian: [1,4,6,4,1]·16 and
//! [1,2,1]·64) `S + 2^(s−1) ≤ 255.5·2^s ≤ 65535`, so the whole filter runs in u16x32 lanes. The u16
//! arithmetic wraps (as the lanes do): every operation is a ring operation mod 2^16 and the true final value is
//! below 2^16, so the wrapped result is exact even where a zero tap multiplies an overflowed pair sum. The scalar
//! [`super::gauss_fixed`] row-first path is the oracle; tests compare both over sizes, borders and strides.
//!
//! With `t < 8` (kernels from a sigma) the horizontal pass runs in f32 instead of u32: `V ≤ 255·Σry` and
//! `S + 2^(s−1) ≤ 255·2^(16−t) + 2^15 < 2^24`, and every term is non-negative, so every product and partial sum is
//! an integer below 2^24, exact in f32 (fused or not); `⌊(S + 2^(s−1)) / 2^s⌋` is then taken on the exact value.
//! The vertical pass stores its u16 sums as f32 for it. f32 lanes multiply-add in one instruction where u32 lanes
//! need a two-µop `vpmulld`; the tap loops are unrolled for the usual lengths (7 to 15 taps).

use super::engine::{self, Symmetry};
use super::vfirst::{self, put};
use crate::border::Border;
use crate::image::{Image, ImageView};
use std::mem::MaybeUninit;
use wide::{f32x16, i32x16, u16x32, u32x16};

const L: usize = 32;

#[inline(always)]
fn ld8(s: &[u8], i: usize) -> u16x32 {
    let a: &[u8; L] = s[i..i + L].try_into().expect("32 bytes");
    u16x32::new(std::array::from_fn(|k| u16::from(a[k])))
}

#[inline(always)]
fn ld16(s: &[u16], i: usize) -> u16x32 {
    let a: [u16; L] = s[i..i + L].try_into().expect("32 u16");
    u16x32::new(a)
}

#[inline(always)]
fn ld16w(s: &[u16], i: usize) -> u32x16 {
    let a: &[u16; 16] = s[i..i + 16].try_into().expect("16 u16");
    u32x16::new(std::array::from_fn(|k| u32::from(a[k])))
}

/// Largest power of two dividing every element (`q` non-zero somewhere), as its log2.
fn pow2_factor(q: &[u64]) -> u32 {
    q.iter().filter(|&&v| v != 0).map(|v| v.trailing_zeros()).min().unwrap_or(0)
}

/// Vertical pass, scalar from `from`: `out[x] = r[c]·l[c][x] + Σ r[c+j]·(l[c+j][x] + l[c−j][x])`.
fn vpass_scalar(r: &[u16], lines: &[&[u8]], out: &mut [u16], from: usize) {
    for x in from..out.len() {
        out[x] = vsum(r, lines, x);
    }
}

/// The vertical sum of column `x` in u16 (wrapping, exact: module doc).
#[inline(always)]
fn vsum(r: &[u16], lines: &[&[u8]], x: usize) -> u16 {
    let c = r.len() / 2;
    let mut s = r[c].wrapping_mul(u16::from(lines[c][x]));
    for j in 1..=c {
        let p = u16::from(lines[c + j][x]).wrapping_add(u16::from(lines[c - j][x]));
        s = s.wrapping_add(r[c + j].wrapping_mul(p));
    }
    s
}

/// [`vsum`] of columns `x..x + 32`.
#[inline(always)]
fn vsum_wide(r: &[u16], lines: &[&[u8]], x: usize) -> u16x32 {
    let c = r.len() / 2;
    let mut s = u16x32::splat(r[c]) * ld8(lines[c], x);
    for j in 1..=c {
        s += u16x32::splat(r[c + j]) * (ld8(lines[c + j], x) + ld8(lines[c - j], x));
    }
    s
}

#[inline(always)]
fn vpass_wide_n<const N: usize>(r: &[u16], _: Symmetry, lines: &[&[u8]], out: &mut [u16]) {
    let (r, lines) = (engine::fixed::<_, N>(r), engine::fixed::<_, N>(lines));
    for x in (0..out.len()).step_by(L) {
        out[x..x + L].copy_from_slice(&vsum_wide(r, lines, x).to_array());
    }
}

/// Vertical pass: the wide part, then the scalar tail.
fn vpass(r: &[u16], lines: &[&[u8]], out: &mut [u16]) {
    let done = out.len() / L * L;
    engine::specialize!(vpass_wide_n, r, Symmetry::Symmetric, lines, &mut out[..done]);
    vpass_scalar(r, lines, out, done);
}

/// Horizontal pass in u16 (t ≥ 8), scalar from `from`: `out[x] = (S + half) >> s`.
fn hpass16_scalar(r: &[u16], s: u32, t: &[u16], out: &mut [MaybeUninit<u8>], from: usize) {
    let c = r.len() / 2;
    let half = (1u16 << s) >> 1;
    for x in from..out.len() {
        let mut v = r[c].wrapping_mul(t[x + c]);
        for i in 1..=c {
            v = v.wrapping_add(r[c + i].wrapping_mul(t[x + c + i].wrapping_add(t[x + c - i])));
        }
        out[x] = MaybeUninit::new((v.wrapping_add(half) >> s) as u8);
    }
}

#[inline(always)]
fn hpass16_wide_n<const N: usize>(r: &[u16], _: Symmetry, s: u32, t: &[u16], out: &mut [MaybeUninit<u8>]) {
    let r = engine::fixed::<_, N>(r);
    let c = r.len() / 2;
    let half = u16x32::splat((1u16 << s) >> 1);
    for x in (0..out.len()).step_by(L) {
        let mut v = u16x32::splat(r[c]) * ld16(t, x + c);
        for i in 1..=c {
            v += u16x32::splat(r[c + i]) * (ld16(t, x + c + i) + ld16(t, x + c - i));
        }
        let v = (v + half).unbounded_shr_scalar(s).to_array();
        put(out, x, v.map(|v| v as u8));
    }
}

/// Horizontal pass in u32 (any t), scalar from `from`.
fn hpass32_scalar(r: &[u32], s: u32, t: &[u16], out: &mut [MaybeUninit<u8>], from: usize) {
    let c = r.len() / 2;
    let half = (1u32 << s) >> 1;
    for x in from..out.len() {
        let mut v = r[c] * u32::from(t[x + c]);
        for i in 1..=c {
            v += r[c + i] * (u32::from(t[x + c + i]) + u32::from(t[x + c - i]));
        }
        out[x] = MaybeUninit::new(((v + half) >> s).min(255) as u8);
    }
}

#[inline(always)]
fn hpass32_wide_n<const N: usize>(r: &[u32], _: Symmetry, s: u32, t: &[u16], out: &mut [MaybeUninit<u8>]) {
    let r = engine::fixed::<_, N>(r);
    let c = r.len() / 2;
    let half = u32x16::splat((1u32 << s) >> 1);
    for x in (0..out.len()).step_by(16) {
        let mut v = u32x16::splat(r[c]) * ld16w(t, x + c);
        for i in 1..=c {
            v += u32x16::splat(r[c + i]) * (ld16w(t, x + c + i) + ld16w(t, x + c - i));
        }
        let v = (v + half).unbounded_shr_scalar(s).min(u32x16::splat(255)).to_array();
        put(out, x, v.map(|v| v as u8));
    }
}

/// Runs `$f::<N>` with `N` the kernel length for the usual lengths of the f32 path, else `N = 0` (any length).
macro_rules! by_len {
    ($f:ident, $k:expr, $($arg:expr),*) => {{
        let k = $k;
        match k.len() {
            7 => $f::<7>(k, $($arg),*),
            9 => $f::<9>(k, $($arg),*),
            11 => $f::<11>(k, $($arg),*),
            13 => $f::<13>(k, $($arg),*),
            15 => $f::<15>(k, $($arg),*),
            _ => $f::<0>(k, $($arg),*),
        }
    }};
}

/// Vertical pass of the f32 path: the u16 sums of [`vpass`] (integers ≤ 65280), stored as f32.
fn vpass_f32(r: &[u16], lines: &[&[u8]], out: &mut [f32]) {
    let done = out.len() / L * L;
    by_len!(vpass_f32_n, r, lines, &mut out[..done]);
    for x in done..out.len() {
        out[x] = f32::from(vsum(r, lines, x));
    }
}

#[inline(always)]
fn vpass_f32_n<const N: usize>(r: &[u16], lines: &[&[u8]], out: &mut [f32]) {
    let (r, lines) = (engine::fixed::<_, N>(r), engine::fixed::<_, N>(lines));
    for x in (0..out.len()).step_by(L) {
        for (d, v) in out[x..x + L].iter_mut().zip(vsum_wide(r, lines, x).to_array()) {
            *d = f32::from(v);
        }
    }
}

/// Horizontal pass of the f32 path, scalar from `from`: the same exact integer arithmetic (module doc).
fn hpass_f32_scalar(r: &[f32], s: u32, t: &[f32], out: &mut [MaybeUninit<u8>], from: usize) {
    let c = r.len() / 2;
    let half = ((1u32 << s) >> 1) as f32;
    for x in from..out.len() {
        let mut v = r[c] * t[x + c];
        for i in 1..=c {
            v += r[c + i] * (t[x + c + i] + t[x + c - i]);
        }
        out[x] = MaybeUninit::new((((v + half) as u32) >> s).min(255) as u8);
    }
}

#[inline(always)]
fn hpass_f32_n<const N: usize>(r: &[f32], s: u32, t: &[f32], out: &mut [MaybeUninit<u8>]) {
    let r = engine::fixed::<_, N>(r);
    let c = r.len() / 2;
    let half = f32x16::splat(((1u32 << s) >> 1) as f32);
    for x in (0..out.len()).step_by(16) {
        // The 2c + 16 inputs of these 16 outputs, as one slice (its length is a constant when N is).
        let win = &t[x..x + 2 * c + 16];
        let ld = |i: usize| crate::simd::ld16(win, i);
        let mut v = f32x16::splat(r[c]) * ld(c);
        for i in 1..=c {
            v = (ld(c + i) + ld(c - i)).mul_add(f32x16::splat(r[c + i]), v);
        }
        let q = ((v + half).trunc_int() >> s).min(i32x16::splat(255)).to_array();
        put(out, x, q.map(|v| v as u8));
    }
}

fn hpass_f32(r: &[f32], s: u32, t: &[f32], out: &mut [MaybeUninit<u8>]) {
    let done = out.len() / 16 * 16;
    by_len!(hpass_f32_n, r, s, t, &mut out[..done]);
    hpass_f32_scalar(r, s, t, out, done);
}

/// The horizontal kernel in the lane type the range allows.
enum HKernel {
    U16(Vec<u16>),
    U32(Vec<u32>),
}

fn hpass(k: &HKernel, s: u32, t: &[u16], out: &mut [MaybeUninit<u8>]) {
    match k {
        HKernel::U16(r) => {
            let done = out.len() / L * L;
            engine::specialize!(hpass16_wide_n, r, Symmetry::Symmetric, s, t, &mut out[..done]);
            hpass16_scalar(r, s, t, out, done);
        }
        HKernel::U32(r) => {
            let done = out.len() / 16 * 16;
            engine::specialize!(hpass32_wide_n, r, Symmetry::Symmetric, s, t, &mut out[..done]);
            hpass32_scalar(r, s, t, out, done);
        }
    }
}

/// Bit-exact u8 Gaussian with the fixed-point kernels `qx`, `qy` (odd length, symmetric, Σ = 256 each).
pub(crate) fn blur_u8(src: ImageView<'_, u8>, qx: &[u64], qy: &[u64], border: Border) -> Image<u8> {
    blur_u8_lanes(src, qx, qy, border, simd_f32())
}

/// [`blur_u8`] with the horizontal pass of kernels from a sigma in f32 (`f32_path`) or u32 lanes (tests run both).
fn blur_u8_lanes(src: ImageView<'_, u8>, qx: &[u64], qy: &[u64], border: Border, f32_path: bool) -> Image<u8> {
    let (ex, ey) = (pow2_factor(qx), pow2_factor(qy));
    let s = 16 - (ex + ey).min(16);
    let ry: Vec<u16> = qy.iter().map(|&v| (v >> ey) as u16).collect();
    let hk = if ex + ey >= 8 {
        HKernel::U16(qx.iter().map(|&v| (v >> ex) as u16).collect())
    } else {
        HKernel::U32(qx.iter().map(|&v| (v >> ex) as u32).collect())
    };
    let cval = border.value().round_ties_even().clamp(0.0, 255.0) as u8;
    let vconst: u16 = ry.iter().map(|&v| v * u16::from(cval)).sum();
    let r = qx.len() / 2;
    if let HKernel::U32(rx) = &hk
        && f32_path
    {
        let rx: Vec<f32> = rx.iter().map(|&v| v as f32).collect();
        return vfirst::run(
            src,
            ry.len(),
            r,
            r,
            border,
            cval,
            f32::from(vconst),
            |lines: &[&[u8]], out: &mut [f32]| vpass_f32(&ry, lines, out),
            |t: &[f32], out: &mut [MaybeUninit<u8>]| hpass_f32(&rx, s, t, out),
        );
    }
    vfirst::run(
        src,
        ry.len(),
        r,
        r,
        border,
        cval,
        vconst,
        |lines: &[&[u8]], out: &mut [u16]| vpass(&ry, lines, out),
        |t: &[u16], out: &mut [MaybeUninit<u8>]| hpass(&hk, s, t, out),
    )
}

/// The f32 horizontal pass is used where f32 lanes multiply-add in one instruction (FMA builds); elsewhere the
/// u32 lanes stay (the results are the same).
const fn simd_f32() -> bool {
    cfg!(target_feature = "fma")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::gauss_fixed::fixed_kernel;
    use crate::filter::gaussian::gaussian_kernel;
    use crate::simd::SimdLevel;

    #[test]
    fn pow2_factors() {
        assert_eq!(pow2_factor(&[16, 64, 96, 64, 16]), 4);
        assert_eq!(pow2_factor(&[64, 128, 64]), 6);
        assert_eq!(pow2_factor(&[256]), 8);
        assert_eq!(pow2_factor(&[1, 20, 214, 20, 1]), 0);
    }

    #[test]
    fn extremes_equal_row_first_oracle() {
        // Tolerance: exact. All-255 and 0/255 block images, where outputs reach 255 (the top of the u8 range and
        // of the exactness bound of the u32 / f32 path).
        let k = |n: usize, sigma: f64| gaussian_kernel(n, sigma).expect("kernel");
        for (kx, ky) in [(k(11, 1.6), k(11, 1.6)), (k(5, 0.0), k(5, 0.0)), (k(15, 2.4), k(7, 0.0))] {
            let (qx, qy) = (fixed_kernel(&kx, 8), fixed_kernel(&ky, 8));
            let (w, h) = (77, 23);
            for img in [
                Image::from_fn(w, h, |_, _| 255u8),
                Image::from_fn(w, h, |x, y| if (x / 19 + y / 9) % 2 == 0 { 255 } else { 0 }),
            ] {
                for b in [Border::Reflect101, Border::Constant(255.0)] {
                    let want = super::super::gauss_fixed::blur_u8(SimdLevel::Scalar, img.view(), &kx, &ky, b);
                    for f32_path in [false, true] {
                        let got = blur_u8_lanes(img.view(), &qx, &qy, b, f32_path);
                        assert!(got.as_slice().contains(&255));
                        assert_eq!(got.as_slice(), want.as_slice(), "{b:?} n={} f32 {f32_path}", kx.len());
                    }
                }
            }
        }
    }

    #[test]
    fn vertical_first_equals_row_first_oracle() {
        // Tolerance: exact (integer sums, see the module doc). Kernels: 1, 3, 5 taps and 7 taps of sigma 0 with
        // 3 (the u16 path), and 7 to 17 taps from a sigma (the u32 / f32 path: every unrolled length 7..=15 of
        // both passes and the generic 17), mixed x/y; widths 0..=3·32+3, heights 1..=5, a strided crop.
        let mut s = 4321u32;
        let mut rnd = || {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (s >> 24) as u8
        };
        let k = |n: usize, sigma: f64| gaussian_kernel(n, sigma).expect("kernel");
        let pairs = [
            (k(3, 0.0), k(3, 0.0)),
            (k(5, 0.0), k(5, 0.0)),
            (k(1, 0.0), k(5, 0.0)),
            (k(5, 0.0), k(3, 0.0)),
            (k(11, 1.6), k(11, 1.6)),
            (k(7, 0.0), k(3, 0.0)),
            // The f32 path's unrolled lengths and a generic one (17).
            (k(9, 1.5), k(13, 2.0)),
            (k(15, 2.4), k(17, 2.8)),
            (k(17, 2.8), k(9, 1.5)),
            (k(7, 1.0), k(15, 2.4)),
            (k(13, 2.0), k(7, 1.0)),
        ];
        let borders = [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(200.0)];
        // Which pairs take the u16 path (t ≥ 8) and which the u32 / f32 one.
        let t: Vec<bool> = pairs
            .iter()
            .map(|(kx, ky)| pow2_factor(&fixed_kernel(kx, 8)) + pow2_factor(&fixed_kernel(ky, 8)) >= 8)
            .collect();
        assert_eq!(t, [true, true, true, true, false, true, false, false, false, false, false]);
        for (kx, ky) in &pairs {
            let (qx, qy) = (fixed_kernel(kx, 8), fixed_kernel(ky, 8));
            for w in (0..=3 * L + 3).step_by(1) {
                for h in 1..=5 {
                    if w == 0 {
                        continue;
                    }
                    let stride = w + 3;
                    let data: Vec<u8> = (0..stride * h + 1).map(|_| rnd()).collect();
                    let v = ImageView::new(&data[1..], w, h, stride).expect("view");
                    for b in borders {
                        let want = super::super::gauss_fixed::blur_u8(SimdLevel::Scalar, v, kx, ky, b);
                        for f32_path in [false, true] {
                            let got = blur_u8_lanes(v, &qx, &qy, b, f32_path);
                            assert_eq!(got.as_slice(), want.as_slice(), "{w}x{h} {b:?} n={} f32 {f32_path}", kx.len());
                        }
                    }
                }
            }
        }
    }
}
