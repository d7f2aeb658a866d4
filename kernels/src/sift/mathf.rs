//! The scalar helpers OpenCV's SIFT relies on, in f32: `cvRound` and `hal::fastAtan2`.
//!
//! ```text
//! fast_atan2(y, x):  c = min(|x|,|y|) / (max(|x|,|y|) + ε)      ε = (float)DBL_EPSILON
//!                    a = (((p7·c² + p5)·c² + p3)·c² + p1)·c      p* = OpenCV's coefficients × 180/π (degrees)
//!                    |y| > |x| → a = 90 − a;  x < 0 → a = 180 − a;  y < 0 → a = 360 − a
//! ```
//! The polynomial has a maximum error of about 0.01° against the true atan2; what matters here is that it is
//! OpenCV's polynomial, so the orientation bins fall where OpenCV's do.

/// OpenCV's atan2 polynomial coefficients (degrees).
/// `(float)(180/π)`, rounded from f64 as OpenCV does.
const DEG: f32 = (180.0 / std::f64::consts::PI) as f32;
const P1: f32 = (0.9997878412794807f64 as f32) * DEG;
const P3: f32 = (-0.3258083974640975f64 as f32) * DEG;
const P5: f32 = (0.1555786518463281f64 as f32) * DEG;
const P7: f32 = (-0.04432655554792128f64 as f32) * DEG;
/// `(float)DBL_EPSILON`, added to the denominator so that (0, 0) gives 0.
const EPS: f32 = f64::EPSILON as f32;

/// `cv::fastAtan2(y, x)` in degrees, in [0, 360).
#[inline]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) fn fast_atan2(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let (c, swap) = if ax >= ay { (ay / (ax + EPS), false) } else { (ax / (ay + EPS), true) };
    let c2 = c * c;
    let mut a = (((P7 * c2 + P5) * c2 + P3) * c2 + P1) * c;
    if swap {
        a = 90.0 - a;
    }
    if x < 0.0 {
        a = 180.0 - a;
    }
    if y < 0.0 {
        a = 360.0 - a;
    }
    a
}

/// `cvRound` of an f32: nearest integer, ties to even (as `lrintf` in the default rounding mode).
#[inline]
pub(crate) fn round_f32(v: f32) -> i32 {
    v.round_ties_even() as i32
}

/// `cvRound` of an f64: nearest integer, ties to even.
#[inline]
pub(crate) fn round_f64(v: f64) -> i32 {
    v.round_ties_even() as i32
}

/// Lanes of the batched gradient helpers.
pub(crate) const LANES: usize = 16;

/// [`fast_atan2`] on 16 lanes: the same operations in the same order, so every lane equals the scalar result.
#[inline]
pub(crate) fn fast_atan2_x16(y: wide::f32x16, x: wide::f32x16) -> wide::f32x16 {
    use wide::f32x16;
    let (ax, ay) = (x.abs(), y.abs());
    let c = ax.fast_min(ay) / (ax.fast_max(ay) + f32x16::splat(EPS));
    let c2 = c * c;
    let a = (((f32x16::splat(P7) * c2 + f32x16::splat(P5)) * c2 + f32x16::splat(P3)) * c2 + f32x16::splat(P1)) * c;
    let zero = f32x16::ZERO;
    let a = ax.simd_ge(ay).select(a, f32x16::splat(90.0) - a);
    let a = x.simd_lt(zero).select(f32x16::splat(180.0) - a, a);
    y.simd_lt(zero).select(f32x16::splat(360.0) - a, a)
}

/// For gradient samples (`dx`, `dy`, exponent argument `w`; the common length is used rounded down to a multiple
/// of [`LANES`]), overwrites `dx` with `ori = fastAtan2(dy, dx)` (degrees) and `dy` with
/// `mag = sqrt(dx² + dy²)·exp(w)` (OpenCV's `fastAtan2`, `magnitude32f` and `exp32f` passes, fused and in place).
pub(crate) fn grad_ori_mag(dx: &mut [f32], dy: &mut [f32], w: &[f32]) {
    let ld = crate::simd::ld16;
    let n = dx.len().min(dy.len()).min(w.len()) / LANES * LANES;
    for i in (0..n).step_by(LANES) {
        let (x, y) = (ld(dx, i), ld(dy, i));
        dx[i..i + LANES].copy_from_slice(&fast_atan2_x16(y, x).to_array());
        let m = (x * x + y * y).sqrt() * ld(w, i).exp();
        dy[i..i + LANES].copy_from_slice(&m.to_array());
    }
}

/// A cache prefetch hint for the line holding `v` (no effect on results; nothing off x86-64).
#[inline(always)]
pub(crate) fn prefetch_line(v: &f32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // SAFETY: a prefetch is only a hint and cannot fault; the pointer comes from a reference.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((v as *const f32).cast::<i8>()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = v;
}

/// A write-intent prefetch of the cache line at address `a` (a hint: never faults, changes no value).
#[inline(always)]
pub(crate) fn prefetch_write(a: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_ET0, _mm_prefetch};
        // SAFETY: a prefetch is only a hint; it does not dereference the address and cannot fault.
        unsafe { _mm_prefetch::<_MM_HINT_ET0>(a as *const i8) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = a;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_is_within_opencv_error_of_atan2() {
        for i in 0..3600 {
            let t = (i as f64 + 0.3) * std::f64::consts::PI / 1800.0;
            let (y, x) = ((t.sin() * 50.0) as f32, (t.cos() * 50.0) as f32);
            let want = (y as f64).atan2(x as f64).to_degrees().rem_euclid(360.0);
            let got = fast_atan2(y, x) as f64;
            let d = (got - want).abs().min(360.0 - (got - want).abs());
            assert!(d < 0.011, "angle {want}: got {got}");
        }
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
        assert_eq!(fast_atan2(0.0, 1.0), 0.0);
    }

    #[test]
    fn fast_atan2_x16_equals_scalar() {
        let ys: [f32; LANES] = std::array::from_fn(|i| i as f32 * 3.7 - 25.0);
        let xs: [f32; LANES] = std::array::from_fn(|i| 20.0 - i as f32 * 2.9);
        let v = fast_atan2_x16(wide::f32x16::from(ys), wide::f32x16::from(xs)).to_array();
        for i in 0..LANES {
            assert_eq!(v[i].to_bits(), fast_atan2(ys[i], xs[i]).to_bits(), "lane {i}");
        }
    }

    #[test]
    fn rounding_is_half_even() {
        assert_eq!(round_f32(2.5), 2);
        assert_eq!(round_f32(3.5), 4);
        assert_eq!(round_f32(-2.5), -2);
        assert_eq!(round_f64(0.5), 0);
    }
}
