//! The bit-exact fixed-point Gaussian of OpenCV's 8U and 16U `GaussianBlur` (`GaussianBlurFixedPoint`).
//!
//! ```text
//! kernel:  for i < n/2:  adj = k[i]·2^F + err;  v = round_half_even(adj);  err = adj − v;  q[i] = q[n−1−i] = v
//!          q[n/2] = 2^F − 2·Σ q[i<n/2]                     (error diffusion, F = 8 for u8, 16 for u16)
//! u8 :     H = Σ qx[i]·pad[x+i]   (u16, never overflows: Σ ≤ 255·256)
//!          V = Σ qy[j]·H_j        (u32)               dst = (V + 2^15) >> 16      (round half up)
//! u16:     H = Σ qx[i]·pad[x+i]   (u32)   V = Σ qy[j]·H_j (u64)   dst = (V + 2^31) >> 32
//! ```
//!
//! Both kernels are symmetric, so the passes fold `q[c+i]·(a + b)`: integer arithmetic, so folding is exact.
//! This row-first code is the scalar oracle of the u8 path (its older u16x16/u32x8 row and column passes are kept
//! and tested); the u8 `wide` level runs the vertical-first [`super::gauss_vf`] (u16x32), which equals it exactly.
//! The u16 path is scalar (plain loops the compiler vectorizes). Tolerance against OpenCV: exact.

use super::engine::{self, Rows, Symmetry};
use crate::border::Border;
use crate::image::{Image, ImageView};
use crate::simd::SimdLevel;
use wide::{u16x8, u16x16, u32x8};

/// Error-diffused fixed-point kernel with `bits` fractional bits (see the module doc).
pub(crate) fn fixed_kernel(k: &[f64], bits: u32) -> Vec<u64> {
    let n = k.len();
    let one = (1u64 << bits) as f64;
    let mut q = vec![0u64; n];
    let mut err = 0.0f64;
    let mut sum = 0u64;
    for i in 0..n / 2 {
        let adj = k[i] * one + err;
        let v = adj.round_ties_even();
        err = adj - v;
        q[i] = v as u64;
        q[n - 1 - i] = v as u64;
        sum += v as u64;
    }
    q[n / 2] = (1u64 << bits) - 2 * sum;
    q
}

/// Saturating conversion of a border value to the pixel range, as OpenCV's `saturate_cast` (round half even).
fn cval_int(v: f64, max: f64) -> f64 {
    v.round_ties_even().clamp(0.0, max)
}

#[inline(always)]
fn ld16(s: &[u8], i: usize) -> u16x16 {
    let a: [u8; 16] = s[i..i + 16].try_into().expect("16 bytes");
    u16x16::from(wide::u8x16::new(a))
}

#[inline(always)]
fn ld32(s: &[u16], i: usize) -> u32x8 {
    let a: [u16; 8] = s[i..i + 8].try_into().expect("8 u16");
    u32x8::from(u16x8::new(a))
}

/// u8 row pass: `out[x] = q[c]·p[x+c] + Σ q[c+i]·(p[x+c+i] + p[x+c−i])`, from index `from`.
fn row_u8_scalar(q: &[u16], pad: &[u8], out: &mut [u16], from: usize) {
    let c = q.len() / 2;
    for x in from..out.len() {
        let mut s = q[c] * u16::from(pad[x + c]);
        for i in 1..=c {
            s += q[c + i] * (u16::from(pad[x + c + i]) + u16::from(pad[x + c - i]));
        }
        out[x] = s;
    }
}

fn row_u8_wide(q: &[u16], pad: &[u8], out: &mut [u16]) -> usize {
    let done = out.len() / 16 * 16;
    engine::specialize!(row_u8_wide_n, q, Symmetry::Symmetric, pad, &mut out[..done]);
    done
}

#[inline(always)]
fn row_u8_wide_n<const N: usize>(q: &[u16], _: Symmetry, pad: &[u8], out: &mut [u16]) {
    let q = engine::fixed::<_, N>(q);
    let c = q.len() / 2;
    for x in (0..out.len()).step_by(16) {
        let mut s = u16x16::splat(q[c]) * ld16(pad, x + c);
        for i in 1..=c {
            s += u16x16::splat(q[c + i]) * (ld16(pad, x + c + i) + ld16(pad, x + c - i));
        }
        out[x..x + 16].copy_from_slice(&s.to_array());
    }
}

/// u8 column pass: `dst = (q[c]·H_c + Σ q[c+j]·(H_{c+j} + H_{c−j}) + 2^15) >> 16`, from index `from`.
fn col_u8_scalar(q: &[u32], rows: &Rows<'_, u16>, out: &mut [u8], from: usize) {
    let c = q.len() / 2;
    for x in from..out.len() {
        let mut s = q[c] * u32::from(rows.get(c)[x]);
        for j in 1..=c {
            s += q[c + j] * (u32::from(rows.get(c + j)[x]) + u32::from(rows.get(c - j)[x]));
        }
        out[x] = ((s + (1 << 15)) >> 16).min(255) as u8;
    }
}

fn col_u8_wide(q: &[u32], rows: &Rows<'_, u16>, out: &mut [u8]) -> usize {
    let done = out.len() / 8 * 8;
    engine::with_lines(
        q.len(),
        |j| rows.get(j),
        |lines| engine::specialize!(col_u8_wide_n, q, Symmetry::Symmetric, lines, &mut out[..done]),
    );
    done
}

#[inline(always)]
fn col_u8_wide_n<const N: usize>(q: &[u32], _: Symmetry, lines: &[&[u16]], out: &mut [u8]) {
    let q = engine::fixed::<_, N>(q);
    let lines = engine::fixed::<_, N>(lines);
    let c = q.len() / 2;
    let half = u32x8::splat(1 << 15);
    for x in (0..out.len()).step_by(8) {
        let mut s = u32x8::splat(q[c]) * ld32(lines[c], x);
        for j in 1..=c {
            s += u32x8::splat(q[c + j]) * (ld32(lines[c + j], x) + ld32(lines[c - j], x));
        }
        let v = (s + half).unbounded_shr_scalar(16).min(u32x8::splat(255)).to_array();
        for (d, v) in out[x..x + 8].iter_mut().zip(v) {
            *d = v as u8;
        }
    }
}

/// Fixed-point Gaussian of an 8-bit image with the (odd-length, symmetric) float kernels `kx`, `ky`.
pub(crate) fn blur_u8(level: SimdLevel, src: ImageView<'_, u8>, kx: &[f64], ky: &[f64], border: Border) -> Image<u8> {
    if level == SimdLevel::Wide {
        return super::gauss_vf::blur_u8(src, &fixed_kernel(kx, 8), &fixed_kernel(ky, 8), border);
    }
    let qx: Vec<u16> = fixed_kernel(kx, 8).into_iter().map(|v| v as u16).collect();
    let qy: Vec<u32> = fixed_kernel(ky, 8).into_iter().map(|v| v as u32).collect();
    let (w, h) = src.size();
    let r = qx.len() / 2;
    let cval = cval_int(border.value(), 255.0) as u8;
    let mut out = Image::<u8>::new(w, h);
    let row = |pad: &mut Vec<u8>, y: Option<usize>, buf: &mut [u16]| {
        engine::pad_row(pad, y.map(|y| src.row(y)), w, r, r, border, cval, |v| v);
        let from = match level {
            SimdLevel::Scalar => 0,
            SimdLevel::Wide => row_u8_wide(&qx, pad, buf),
        };
        row_u8_scalar(&qx, pad, buf, from);
    };
    let col = |rows: &Rows<'_, u16>, dst: &mut [u8]| {
        let from = match level {
            SimdLevel::Scalar => 0,
            SimdLevel::Wide => col_u8_wide(&qy, rows, dst),
        };
        col_u8_scalar(&qy, rows, dst, from);
    };
    engine::run::<u16, u8, Vec<u8>, _, _>(out.as_mut_slice(), w, h, qy.len(), border, row, col);
    out
}

/// Fixed-point Gaussian of a 16-bit image (16 fractional bits, u32 rows, u64 columns). Scalar only.
pub(crate) fn blur_u16(src: ImageView<'_, u16>, kx: &[f64], ky: &[f64], border: Border) -> Image<u16> {
    let qx: Vec<u32> = fixed_kernel(kx, 16).into_iter().map(|v| v as u32).collect();
    let qy = fixed_kernel(ky, 16);
    let (w, h) = src.size();
    let (r, cy) = (qx.len() / 2, qy.len() / 2);
    let cval = cval_int(border.value(), 65535.0) as u16;
    let mut out = Image::<u16>::new(w, h);
    let row = |pad: &mut Vec<u16>, y: Option<usize>, buf: &mut [u32]| {
        engine::pad_row(pad, y.map(|y| src.row(y)), w, r, r, border, cval, |v| v);
        for (x, o) in buf.iter_mut().enumerate() {
            let mut s = qx[r] * u32::from(pad[x + r]);
            for i in 1..=r {
                s += qx[r + i] * (u32::from(pad[x + r + i]) + u32::from(pad[x + r - i]));
            }
            *o = s;
        }
    };
    let col = |rows: &Rows<'_, u32>, dst: &mut [u16]| {
        for (x, o) in dst.iter_mut().enumerate() {
            let mut s = qy[cy] * u64::from(rows.get(cy)[x]);
            for j in 1..=cy {
                s += qy[cy + j] * (u64::from(rows.get(cy + j)[x]) + u64::from(rows.get(cy - j)[x]));
            }
            *o = ((s + (1 << 31)) >> 32).min(65535) as u16;
        }
    };
    engine::run::<u32, u16, Vec<u16>, _, _>(out.as_mut_slice(), w, h, qy.len(), border, row, col);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_kernels_sum_to_one() {
        // Values from OpenCV's error diffusion on getGaussianKernel(5, 0) = [1, 4, 6, 4, 1]/16: exact ×16.
        assert_eq!(fixed_kernel(&[0.0625, 0.25, 0.375, 0.25, 0.0625], 8), vec![16, 64, 96, 64, 16]);
        let k = [0.1, 0.2, 0.4, 0.2, 0.1];
        assert_eq!(fixed_kernel(&k, 16).iter().sum::<u64>(), 65536);
    }

    #[test]
    fn wide_u8_equals_scalar() {
        // Tolerance: exact (integer arithmetic).
        let mut s = 12345u32;
        let mut rnd = || {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (s >> 24) as u8
        };
        for q in [vec![256u16], vec![64, 128, 64], vec![16, 64, 96, 64, 16], vec![1, 20, 60, 94, 60, 20, 1]] {
            let qy: Vec<u32> = q.iter().map(|&v| u32::from(v)).collect();
            for w in 0..=3 * 16 + 3 {
                let pad: Vec<u8> = (0..w + q.len() - 1).map(|_| rnd()).collect();
                let (mut a, mut b) = (vec![0u16; w], vec![0u16; w]);
                row_u8_scalar(&q, &pad, &mut a, 0);
                let from = row_u8_wide(&q, &pad, &mut b);
                row_u8_scalar(&q, &pad, &mut b, from);
                assert_eq!(a, b);
                let ring: Vec<u16> = (0..w * q.len()).map(|_| u16::from(rnd()) * 250).collect();
                let slots: Vec<usize> = (0..q.len()).rev().collect();
                let rows = Rows::for_test(&ring, &slots, w);
                let (mut c, mut d) = (vec![0u8; w], vec![0u8; w]);
                col_u8_scalar(&qy, &rows, &mut c, 0);
                let from = col_u8_wide(&qy, &rows, &mut d);
                col_u8_scalar(&qy, &rows, &mut d, from);
                assert_eq!(c, d);
            }
        }
    }
}
