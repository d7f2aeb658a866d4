//! `pyr_up` rows: horizontal up-sampling of up to three source rows, then the vertical combination.
//!
//! Scalar only: `pyr_up` is not on the optical-flow path; LLVM vectorises the vertical pass.

use crate::simd::SimdLevel;
use std::ops::Range;

/// Per-type arithmetic of `pyr_up`.
pub trait UpPixel: crate::Pixel {
    /// Accumulator (`u32` for `u8`, `f32` for `f32`).
    type UpAcc: Copy + Default + Send + Sync;
    /// `src(a) + 6·src(b) + src(c)`.
    fn even(a: Self, b: Self, c: Self) -> Self::UpAcc;
    /// `4·(src(a) + src(b))`.
    fn odd(a: Self, b: Self) -> Self::UpAcc;
    /// Vertical even row, descaled: `descale(r0 + 6·r1 + r2)`.
    fn v_even(a: Self::UpAcc, b: Self::UpAcc, c: Self::UpAcc) -> Self;
    /// Vertical odd row, descaled: `descale(4·(r1 + r2))`.
    fn v_odd(a: Self::UpAcc, b: Self::UpAcc) -> Self;
}

impl UpPixel for u8 {
    type UpAcc = u32;
    #[inline]
    fn even(a: u8, b: u8, c: u8) -> u32 {
        u32::from(a) + u32::from(b) * 6 + u32::from(c)
    }
    #[inline]
    fn odd(a: u8, b: u8) -> u32 {
        (u32::from(a) + u32::from(b)) * 4
    }
    #[inline]
    fn v_even(a: u32, b: u32, c: u32) -> u8 {
        ((a + b * 6 + c + 32) >> 6) as u8
    }
    #[inline]
    fn v_odd(a: u32, b: u32) -> u8 {
        (((a + b) * 4 + 32) >> 6) as u8
    }
}

impl UpPixel for f32 {
    type UpAcc = f32;
    #[inline]
    fn even(a: f32, b: f32, c: f32) -> f32 {
        a + b * 6.0 + c
    }
    #[inline]
    fn odd(a: f32, b: f32) -> f32 {
        (a + b) * 4.0
    }
    #[inline]
    fn v_even(a: f32, b: f32, c: f32) -> f32 {
        (a + b * 6.0 + c) * (1.0 / 64.0)
    }
    #[inline]
    fn v_odd(a: f32, b: f32) -> f32 {
        ((a + b) * 4.0) * (1.0 / 64.0)
    }
}

/// Index −1 reflects to 1 (0 for a single pixel), index `n` replicates `n − 1` (OpenCV's `pyrUp` edges).
#[inline]
fn up_index(p: isize, n: usize) -> usize {
    if p < 0 { usize::from(n > 1) } else { (p as usize).min(n - 1) }
}

fn up_row<T: UpPixel>(s: &[T], out: &mut [T::UpAcc]) {
    let n = s.len();
    for x in 0..n {
        let xi = x as isize;
        out[2 * x] = T::even(s[up_index(xi - 1, n)], s[x], s[up_index(xi + 1, n)]);
        out[2 * x + 1] = T::odd(s[x], s[up_index(xi + 1, n)]);
    }
}

/// Output rows `rows` of `pyr_up(src)` into the packed `band` (`2w` per row).
pub(crate) fn up_band<T: UpPixel>(src: crate::ImageView<'_, T>, _level: SimdLevel, rows: Range<usize>, band: &mut [T]) {
    let (w, h) = src.size();
    let dw = 2 * w;
    let mut r: [Vec<T::UpAcc>; 3] = std::array::from_fn(|_| vec![T::UpAcc::default(); dw]);
    for (i, yy) in rows.enumerate() {
        let y = (yy / 2) as isize;
        let out = &mut band[i * dw..(i + 1) * dw];
        if yy % 2 == 0 {
            for (k, d) in [-1isize, 0, 1].into_iter().enumerate() {
                up_row(src.row(up_index(y + d, h)), &mut r[k]);
            }
            for x in 0..dw {
                out[x] = T::v_even(r[0][x], r[1][x], r[2][x]);
            }
        } else {
            for (k, d) in [0isize, 1].into_iter().enumerate() {
                up_row(src.row(up_index(y + d, h)), &mut r[k]);
            }
            for x in 0..dw {
                out[x] = T::v_odd(r[0][x], r[1][x]);
            }
        }
    }
}
