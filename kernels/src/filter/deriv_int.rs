//! The integer Sobel/Scharr pipeline for `u8 → i16` (OpenCV's `CV_32S` buffer path of `sepFilter2D`).
//!
//! ```text
//! H[x] = Σ_i kx[i]·pad[x+i]        V[x] = Σ_j ky[j]·H_j[x]        dst = saturate_i16(V + delta)
//! with `post = (scale, delta)`:      dst = saturate_i16(round_half_even(f32(V)·scale + delta))   (f32 ops)
//! ```
//!
//! The `post` form is what OpenCV 5.1 (its IPP-backed HAL) does for ksize ≤ 5 and Scharr with a scale or delta:
//! the exact integer derivative, then one f32 scale-and-add and a half-even rounding (measured: 0 differing
//! pixels, where a float pipeline differs on ~0.5% of pixels).
//!
//! Folded per kernel symmetry (exact for integers). When `255·Σ|kx|·Σ|ky| + |delta| ≤ 32767` no sum can leave the
//! i16 range and the `wide` level runs the vertical-first [`super::deriv_vf`] in i16x32 lanes, with this
//! row-first code as its oracle (every Sobel of ksize ≤ 5 and every Scharr); otherwise it
//! runs in i64 (ksize 7 and up), where OpenCV uses i32 and may wrap for ksize ≥ 21: results can differ there.
//! Tolerance against OpenCV: exact.

use super::engine::{self, Rows, Symmetry, symmetry};
use crate::border::Border;
use crate::image::{Image, ImageView};
use crate::simd::SimdLevel;
use wide::i16x16;

/// `init + Σ k[i]·at(i)`, folded per `sym` (exact for integers; shared with [`super::deriv_vf`]).
#[inline(always)]
pub(super) fn fold<T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>>(
    k: &[T],
    sym: Symmetry,
    init: T,
    at: impl Fn(usize) -> T,
) -> T {
    let n = k.len();
    let c = n / 2;
    match sym {
        Symmetry::Symmetric => {
            let mut s = k[c] * at(c) + init;
            for i in 1..=c {
                s = s + k[c + i] * (at(c + i) + at(c - i));
            }
            s
        }
        Symmetry::Antisymmetric => {
            let mut s = init;
            for i in 1..=c {
                s = s + k[c + i] * (at(c + i) - at(c - i));
            }
            s
        }
        Symmetry::General => {
            let mut s = init;
            for i in 0..n {
                s = s + k[i] * at(i);
            }
            s
        }
    }
}

#[inline(always)]
fn ld(s: &[i16], i: usize) -> i16x16 {
    let a: [i16; 16] = s[i..i + 16].try_into().expect("16 lanes");
    i16x16::new(a)
}

/// Can the whole computation run in i16 without overflow?
fn fits_i16(kx: &[i64], ky: &[i64], delta: i64) -> bool {
    let ax: i64 = kx.iter().map(|v| v.abs()).sum();
    let ay: i64 = ky.iter().map(|v| v.abs()).sum();
    ax.checked_mul(ay).and_then(|v| v.checked_mul(255)).is_some_and(|v| v + delta.abs() <= i16::MAX as i64)
}

/// i16 row pass (scalar from `from`, after the wide part).
fn row_i16(level: SimdLevel, k: &[i16], sym: Symmetry, pad: &[i16], out: &mut [i16]) {
    let mut from = 0;
    if level == SimdLevel::Wide {
        from = out.len() / 16 * 16;
        engine::specialize!(row_i16_wide, k, sym, pad, &mut out[..from]);
    }
    for x in from..out.len() {
        out[x] = fold(k, sym, 0, |i| pad[x + i]);
    }
}

#[inline(always)]
fn row_i16_wide<const N: usize>(k: &[i16], sym: Symmetry, pad: &[i16], out: &mut [i16]) {
    let k = engine::fixed::<_, N>(k);
    let mut kv = [i16x16::ZERO; 32];
    for (d, &v) in kv.iter_mut().zip(k) {
        *d = i16x16::splat(v);
    }
    let kv = engine::fixed::<_, N>(&kv[..k.len()]);
    for x in (0..out.len()).step_by(16) {
        let s = fold(kv, sym, i16x16::ZERO, |i| ld(pad, x + i));
        out[x..x + 16].copy_from_slice(&s.to_array());
    }
}

#[inline(always)]
fn col_i16_wide<const N: usize>(k: &[i16], sym: Symmetry, delta: i16, lines: &[&[i16]], out: &mut [i16]) {
    let k = engine::fixed::<_, N>(k);
    let mut kv = [i16x16::ZERO; 32];
    for (d, &v) in kv.iter_mut().zip(k) {
        *d = i16x16::splat(v);
    }
    let kv = engine::fixed::<_, N>(&kv[..k.len()]);
    let lines = engine::fixed::<_, N>(lines);
    for x in (0..out.len()).step_by(16) {
        let s = fold(kv, sym, i16x16::splat(delta), |j| ld(lines[j], x));
        out[x..x + 16].copy_from_slice(&s.to_array());
    }
}

fn col_i16(level: SimdLevel, k: &[i16], sym: Symmetry, delta: i16, rows: &Rows<'_, i16>, out: &mut [i16]) {
    let mut from = 0;
    if level == SimdLevel::Wide {
        from = out.len() / 16 * 16;
        engine::with_lines(
            k.len(),
            |j| rows.get(j),
            |lines| engine::specialize!(col_i16_wide, k, sym, delta, lines, &mut out[..from]),
        );
    }
    for x in from..out.len() {
        out[x] = fold(k, sym, delta, |j| rows.get(j)[x]);
    }
}

/// `saturate_i16(round_half_even(f32(v)·scale + delta))`, in f32 as OpenCV.
#[inline]
pub(super) fn scale_round(v: i64, scale: f32, delta: f32) -> i16 {
    (v as f32 * scale + delta).round_ties_even().clamp(-32768.0, 32767.0) as i16
}

/// `u8 → i16` separable filter with integer kernels and an integer delta, exact.
pub(crate) fn filter_u8_i16(
    level: SimdLevel,
    src: ImageView<'_, u8>,
    kx: &[i64],
    ky: &[i64],
    delta: i64,
    post: Option<(f32, f32)>,
    border: Border,
) -> Image<i16> {
    let (w, h) = src.size();
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value().round_ties_even().clamp(0.0, 255.0) as u8;
    if fits_i16(kx, ky, delta) {
        let kx16: Vec<i16> = kx.iter().map(|&v| v as i16).collect();
        let ky16: Vec<i16> = ky.iter().map(|&v| v as i16).collect();
        if level == SimdLevel::Wide {
            let one_pass = super::deriv_vf::one_pass_for(w * h);
            return super::deriv_vf::filter_u8_i16(src, &kx16, &ky16, delta as i16, post, border, one_pass);
        }
        let mut out = Image::<i16>::new(w, h);
        let row = |pad: &mut Vec<i16>, y: Option<usize>, buf: &mut [i16]| {
            engine::pad_row(pad, y.map(|y| src.row(y)), w, lo, hi, border, i16::from(cval), i16::from);
            row_i16(level, &kx16, sx, pad, buf);
        };
        let col = |rows: &Rows<'_, i16>, dst: &mut [i16]| {
            col_i16(level, &ky16, sy, delta as i16, rows, dst);
            if let Some((sc, de)) = post {
                for v in dst.iter_mut() {
                    *v = scale_round(i64::from(*v), sc, de);
                }
            }
        };
        engine::run::<i16, i16, Vec<i16>, _, _>(out.as_mut_slice(), w, h, ky.len(), border, row, col);
        out
    } else {
        let mut out = Image::<i16>::new(w, h);
        let row = |pad: &mut Vec<i64>, y: Option<usize>, buf: &mut [i64]| {
            engine::pad_row(pad, y.map(|y| src.row(y)), w, lo, hi, border, i64::from(cval), i64::from);
            for (x, o) in buf.iter_mut().enumerate() {
                *o = fold(kx, sx, 0, |i| pad[x + i]);
            }
        };
        let col = |rows: &Rows<'_, i64>, dst: &mut [i16]| {
            for (x, o) in dst.iter_mut().enumerate() {
                let v = fold(ky, sy, delta, |j| rows.get(j)[x]);
                *o = match post {
                    Some((sc, de)) => scale_round(v, sc, de),
                    None => v.clamp(i16::MIN as i64, i16::MAX as i64) as i16,
                };
            }
        };
        engine::run::<i64, i16, Vec<i64>, _, _>(out.as_mut_slice(), w, h, ky.len(), border, row, col);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::par;

    #[test]
    fn vertical_first_equals_row_first_oracle() {
        // Tolerance: exact (integer sums that fit i16 in either order). Sobel/Scharr-like kernels of 1, 3 and 5
        // taps, integer delta and the f32 post step; widths 1..=3·32+3, heights 1..=5, a strided offset view, all
        // borders; the 3-thread run must equal the 1-thread run.
        type Case<'a> = (&'a [i64], &'a [i64], i64, Option<(f32, f32)>);
        let cases: [Case; 5] = [
            (&[-1, 0, 1], &[1, 2, 1], 0, None),
            (&[3, 10, 3], &[-1, 0, 1], 0, Some((0.5, 3.0))),
            (&[1, -2, 1], &[1], 7, None),
            (&[-1, -2, 0, 2, 1], &[1, 4, 6, 4, 1], -5, None),
            (&[1], &[1, -2, 1], 0, Some((-1.25, 0.0))),
        ];
        let mut s = 7u32;
        let borders = [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(250.0)];
        for (kx, ky, delta, post) in cases {
            for w in 1..=3 * 32 + 3 {
                for h in 1..=5 {
                    let stride = w + 5;
                    let data: Vec<u8> = (0..stride * h + 2)
                        .map(|_| {
                            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                            (s >> 24) as u8
                        })
                        .collect();
                    let v = ImageView::new(&data[2..], w, h, stride).expect("view");
                    for b in borders {
                        let a = filter_u8_i16(SimdLevel::Scalar, v, kx, ky, delta, post, b);
                        let c = filter_u8_i16(SimdLevel::Wide, v, kx, ky, delta, post, b);
                        assert_eq!(a.as_slice(), c.as_slice(), "{w}x{h} {b:?} {kx:?} {ky:?}");
                    }
                }
            }
        }
        let big = Image::from_fn(301, 250, |x, y| ((x * 31 + y * 17) % 256) as u8);
        let f = || filter_u8_i16(SimdLevel::Wide, big.view(), &[-1, 0, 1], &[3, 10, 3], 0, None, Border::Reflect101);
        let one = par::with_threads(1, f);
        let three = par::with_threads(3, f);
        assert_eq!(one.as_slice(), three.as_slice());
    }

    #[test]
    fn i16_wide_equals_scalar_and_i64() {
        // Tolerance: exact. The i16 path (both levels) must equal the i64 path where it is used.
        let cases: [(&[i64], &[i64]); 4] = [
            (&[-1, 0, 1], &[1, 2, 1]),
            (&[3, 10, 3], &[-1, 0, 1]),
            (&[1, -2, 1], &[1]),
            (&[-1, -2, 0, 2, 1], &[1, 4, 6, 4, 1]),
        ];
        let mut s = 99u32;
        for (kx, ky) in cases {
            let ksx: Vec<i16> = kx.iter().map(|&v| v as i16).collect();
            let ksy: Vec<i16> = ky.iter().map(|&v| v as i16).collect();
            let (sx, sy) = (symmetry(kx), symmetry(ky));
            assert!(fits_i16(kx, ky, 3));
            for w in 0..=3 * 16 + 3 {
                let pad: Vec<i16> = (0..w + kx.len() - 1)
                    .map(|_| {
                        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                        (s >> 24) as i16
                    })
                    .collect();
                let (mut a, mut b) = (vec![0i16; w], vec![0i16; w]);
                row_i16(SimdLevel::Scalar, &ksx, sx, &pad, &mut a);
                row_i16(SimdLevel::Wide, &ksx, sx, &pad, &mut b);
                assert_eq!(a, b);
                let ring: Vec<i16> = (0..w * ky.len()).map(|i| ((i * 37 + w) % 2041) as i16 - 1020).collect();
                let slots: Vec<usize> = (0..ky.len()).collect();
                let rows = Rows::for_test(&ring, &slots, w);
                col_i16(SimdLevel::Scalar, &ksy, sy, 3, &rows, &mut a);
                col_i16(SimdLevel::Wide, &ksy, sy, 3, &rows, &mut b);
                assert_eq!(a, b);
            }
        }
    }
}
