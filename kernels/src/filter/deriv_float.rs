//! OpenCV's float path of `Sobel`/`Scharr` to `i16` (a non-integer scaled kernel), in its exact operation order.
//!
//! ```text
//! row  (u8 → f32, kx of n taps, all taps in order):   R[x] = kx[0]·p[x];  R[x] = fma(p[x+i], kx[i], R[x]),  i = 1..n
//! col  (f32 → i16, ky of 2r+1 taps, folded):
//!      symmetric:      s = fma(C_0, ky[r], delta);        s = fma(C_j + C_−j, ky[r+j], s),  j = 1..=r
//!      antisymmetric:  s = delta;                         s = fma(C_j − C_−j, ky[r+j], s),  j = 1..=r
//!      dst = saturate_i16(round_half_even(s))           (|s| ≥ 2³¹ or NaN gives −32768, as cvRound)
//! where fma is fused (one rounding) or not (rounded product, rounded add), on FMA builds:
//!      row:  fused for x < ⌊w/32⌋·32, not fused after
//!      col:  fused for x < ⌊w/4⌋·4; in the last w mod 4 columns only the symmetric first step is fused
//! and never fused on builds without FMA (fma here is `wide`'s `mul_add`: the instruction, never software).
//! ```
//!
//! This is `sepFilter2D` with `f32` kernels as OpenCV 5.1 runs it for `u8 → i16` when the scale makes a kernel
//! non-integer (`RowFilter<uchar, float, RowVec_8u32f>` then `SymmColumnFilter<Cast<float, short>,
//! SymmColumnVec_32f16s>`), for what its IPP HAL does not take (ksize ≥ 7, or the Reflect border). OpenCV runs
//! these loops in its AVX2 dispatch on this CPU: the vector lanes (32 u8 columns per row step, 8 f32 columns per
//! column step) fuse, and its compiled scalar tails fuse in some places and not in others. The fusion map above was
//! measured against the 5.1.0 wheel, column by column (row pass: widths 1..=39, 61, 70, 100, 135; column pass and
//! the whole model: widths 5, 7, 37, 61, 77, 100, 117, 135, 192; orders 1..=3 of ksize 3, 5, 7, 9 and Scharr, four
//! scales, three deltas, the borders IPP does not take): it reproduces every pixel (where the antisymmetric first
//! step could not be told apart, the non-fused form of OpenCV's scalar code is kept).
//! Builds without FMA never fuse, as OpenCV's SSE dispatch (not measured here). Tolerance against OpenCV: exact.

use super::vfirst::{build_rows_uninit, put};
use crate::border::Border;
use crate::image::{Image, ImageView};
use crate::simd::SimdLevel;
use std::mem::MaybeUninit;
use wide::{f32x4, f32x16};

/// Whether this build fuses multiply-adds: `wide`'s `mul_add` is the hardware fma on x86 with FMA and on
/// aarch64 (OpenCV's dispatched AVX2/AVX-512 code fuses on such CPUs), else a product then an add.
const FUSED: bool = cfg!(any(
    all(target_arch = "x86_64", target_feature = "fma"),
    all(target_arch = "aarch64", target_feature = "neon")
));

const L: usize = 16;

/// `a·b + c`, rounded once when [`FUSED`] (the hardware instruction through `wide`; never a software fma).
#[inline(always)]
fn fmadd(a: f32, b: f32, c: f32) -> f32 {
    f32x4::splat(a).mul_add(f32x4::splat(b), f32x4::splat(c)).to_array()[0]
}

/// `a·b + c` with two roundings (OpenCV's single tail columns).
#[inline(always)]
fn mul_then_add(a: f32, b: f32, c: f32) -> f32 {
    a * b + c
}

/// OpenCV's `saturate_cast<short>(float)`: round half to even; out of the i32 range (or NaN) gives −32768.
#[inline(always)]
fn to_i16(v: f32) -> i16 {
    if v.abs() < 2_147_483_648.0 { v.round_ties_even().clamp(-32768.0, 32767.0) as i16 } else { i16::MIN }
}

/// Row pass of one padded source row `p` (`out.len() + kx.len() − 1` values) into `out`.
fn row_pass(level: SimdLevel, kx: &[f32], p: &[f32], out: &mut [f32]) {
    let w = out.len();
    let fused_end = if FUSED { w / 32 * 32 } else { 0 };
    let mut from = 0;
    if level == SimdLevel::Wide {
        // The lanes fuse exactly when the scalar columns they replace do.
        from = if FUSED { fused_end } else { w / L * L };
        let kv: Vec<f32x16> = kx.iter().map(|&k| f32x16::splat(k)).collect();
        for (c, o) in out[..from].chunks_exact_mut(L).enumerate() {
            let x = c * L;
            let ld = |i: usize| f32x16::new(p[x + i..x + i + L].try_into().expect("16 lanes"));
            let mut s = ld(0) * kv[0];
            for (i, &k) in kv.iter().enumerate().skip(1) {
                s = ld(i).mul_add(k, s);
            }
            o.copy_from_slice(&s.to_array());
        }
    }
    for x in from..w {
        let op = if x < fused_end { fmadd } else { mul_then_add };
        let mut s = p[x] * kx[0];
        for (i, &k) in kx.iter().enumerate().skip(1) {
            s = op(p[x + i], k, s);
        }
        out[x] = s;
    }
}

/// Column pass: `lines[j]` is the row-filtered line at vertical tap `j` (`ky.len()` lines, each `out.len()`).
fn col_pass(level: SimdLevel, ky: &[f32], sym: bool, delta: f32, lines: &[&[f32]], out: &mut [MaybeUninit<i16>]) {
    let w = out.len();
    let r = ky.len() / 2;
    let mut from = 0;
    if level == SimdLevel::Wide {
        from = w / L * L;
        let kv: Vec<f32x16> = ky.iter().map(|&k| f32x16::splat(k)).collect();
        let dv = f32x16::splat(delta);
        for x in (0..from).step_by(L) {
            let ld = |j: usize| f32x16::new(lines[j][x..x + L].try_into().expect("16 lanes"));
            let mut s = if sym { ld(r).mul_add(kv[r], dv) } else { dv };
            for j in 1..=r {
                let pair = if sym { ld(r + j) + ld(r - j) } else { ld(r + j) - ld(r - j) };
                s = pair.mul_add(kv[r + j], s);
            }
            put(out, x, s.to_array().map(to_i16));
        }
    }
    let fused_end = if FUSED { w / 4 * 4 } else { 0 };
    for x in from..w {
        let op = if x < fused_end { fmadd } else { mul_then_add };
        let first = if FUSED { fmadd } else { mul_then_add };
        let mut s = if sym { first(lines[r][x], ky[r], delta) } else { delta };
        for j in 1..=r {
            let pair = if sym { lines[r + j][x] + lines[r - j][x] } else { lines[r + j][x] - lines[r - j][x] };
            s = op(pair, ky[r + j], s);
        }
        out[x] = MaybeUninit::new(to_i16(s));
    }
}

/// Per-thread scratch: the padded source row and a ring of row-filtered lines tagged by padded row position.
#[derive(Default)]
struct Ring {
    pad: Vec<f32>,
    lines: Vec<Vec<f32>>,
    tags: Vec<Option<isize>>,
}

/// `u8 → i16` Sobel/Scharr with f32 kernels `kx`, `ky` (odd lengths; `ky` symmetric or antisymmetric) and `delta`.
pub(crate) fn filter_u8_i16(
    level: SimdLevel,
    src: ImageView<'_, u8>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
) -> Image<i16> {
    let (w, h) = src.size();
    let (n, m) = (kx.len(), ky.len());
    let (rx, ry) = (n / 2, m / 2);
    let sym = (0..m).all(|j| ky[j] == ky[m - 1 - j]);
    debug_assert!(sym || (0..m).all(|j| ky[j] == -ky[m - 1 - j]), "Sobel/Scharr column kernels are (anti)symmetric");
    let cval = f32::from(border.value().round_ties_even().clamp(0.0, 255.0) as u8);
    build_rows_uninit(w, h, |st: &mut Ring, y, out: &mut [MaybeUninit<i16>]| {
        if st.lines.len() != m {
            st.lines = vec![vec![0.0; w]; m];
            st.tags = vec![None; m];
        }
        for j in 0..m {
            let p = y as isize + j as isize - ry as isize;
            let slot = p.rem_euclid(m as isize) as usize;
            if st.tags[slot] == Some(p) {
                continue;
            }
            let row = border.index(p, h).map(|r| src.row(r));
            st.pad.clear();
            st.pad.extend((0..w + n - 1).map(|i| {
                let c = border.index(i as isize - rx as isize, w);
                match (row, c) {
                    (Some(row), Some(c)) => f32::from(row[c]),
                    _ => cval,
                }
            }));
            row_pass(level, kx, &st.pad, &mut st.lines[slot]);
            st.tags[slot] = Some(p);
        }
        let lines: Vec<&[f32]> = (0..m)
            .map(|j| {
                let p = y as isize + j as isize - ry as isize;
                &st.lines[p.rem_euclid(m as isize) as usize][..]
            })
            .collect();
        col_pass(level, ky, sym, delta, &lines, out);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::par;
    use crate::test_util::noise32 as noise;

    #[test]
    fn wide_equals_scalar_and_parallel_equals_sequential() {
        // Tolerance: exact. Both levels evaluate the same operations in the same order (the wide lanes fuse
        // exactly where the scalar columns do); widths 1..=3·16+3, heights 1..=5, strided offset views, borders.
        let s = 0.3f32;
        let cases: [(&[f32], &[f32]); 4] = [
            (&[-1.0, 0.0, 1.0], &[s, 2.0 * s, s]),
            (&[-1.0, -2.0, 0.0, 2.0, 1.0], &[s, 4.0 * s, 6.0 * s, 4.0 * s, s]),
            (&[s, 2.0 * s, s], &[-1.0, 0.0, 1.0]),
            (&[-1.0, 0.0, 1.0], &[0.7]),
        ];
        let borders = [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(7.0)];
        for (kx, ky) in cases {
            for w in 1..=3 * L + 3 {
                for h in 1..=5 {
                    let stride = w + 3;
                    let buf = noise(stride * h + 1, (w * 7 + h) as u32);
                    let v = ImageView::new(&buf[1..], w, h, stride).expect("view");
                    for b in borders {
                        let a = filter_u8_i16(SimdLevel::Scalar, v, kx, ky, 1.5, b);
                        let c = filter_u8_i16(SimdLevel::Wide, v, kx, ky, 1.5, b);
                        assert_eq!(a.as_slice(), c.as_slice(), "{w}x{h} {b:?} {kx:?} {ky:?}");
                    }
                }
            }
        }
        let buf = noise(301 * 203, 5);
        let v = ImageView::from_slice(&buf, 301, 203).expect("view");
        let f = || filter_u8_i16(SimdLevel::Wide, v, &[-1.0, 0.0, 1.0], &[s, 2.0 * s, s], 1.5, Border::Reflect);
        assert_eq!(par::with_threads(1, f).as_slice(), par::with_threads(3, f).as_slice());
    }

    #[test]
    fn matches_a_direct_f64_sum_within_rounding() {
        // Tolerance: |got − round(exact)| ≤ 1 (the f32 operation order may flip a value near a half), and a
        // uniform image gives the exact constant. Checks the ring of lines and the borders against Border::index.
        let (w, h) = (23, 9);
        let buf = noise(w * h, 3);
        let v = ImageView::from_slice(&buf, w, h).expect("view");
        let (kx, ky) = ([-1.0f32, -2.0, 0.0, 2.0, 1.0], [0.3f32, 0.9, 0.3]);
        for b in [Border::Reflect, Border::Constant(40.0)] {
            let got = filter_u8_i16(SimdLevel::Wide, v, &kx, &ky, 0.5, b);
            for y in 0..h {
                for x in 0..w {
                    let mut e = 0.5f64;
                    for (j, &cy) in ky.iter().enumerate() {
                        for (i, &cx) in kx.iter().enumerate() {
                            let px = border_px(&v, b, x as isize + i as isize - 2, y as isize + j as isize - 1);
                            e += f64::from(cx) * f64::from(cy) * px;
                        }
                    }
                    let d = (f64::from(got.row(y)[x]) - e.round()).abs();
                    assert!(d <= 1.0, "{b:?} ({x},{y}) got {} want ≈{e}", got.row(y)[x]);
                }
            }
        }
        let flat = vec![100u8; 40 * 4];
        let v = ImageView::from_slice(&flat, 40, 4).expect("view");
        let got = filter_u8_i16(SimdLevel::Wide, v, &[0.25, 0.5, 0.25], &[-1.0, 0.0, 1.0], -2.0, Border::Reflect);
        assert!(got.as_slice().iter().all(|&g| g == -2));
    }

    fn border_px(v: &ImageView<'_, u8>, b: Border, x: isize, y: isize) -> f64 {
        match (b.index(x, v.size().0), b.index(y, v.size().1)) {
            (Some(x), Some(y)) => f64::from(v.row(y)[x]),
            _ => b.value(),
        }
    }

    #[test]
    fn saturation_follows_cv_round() {
        // Tolerance: exact. cvRound of a float beyond the i32 range gives INT_MIN, which saturates to −32768.
        assert_eq!((to_i16(40000.4), to_i16(-40000.0), to_i16(2.5), to_i16(-3.5)), (32767, -32768, 2, -4));
        assert_eq!((to_i16(f32::INFINITY), to_i16(3.0e9), to_i16(f32::NAN)), (-32768, -32768, -32768));
    }
}
