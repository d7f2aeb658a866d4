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
///
/// On AVX2 + FMA builds without AVX-512 the blocks go through [`avx2::grad_ori_mag`] (the same operations as the
/// `wide` code, 8 lanes a vector and two vectors a step); elsewhere through [`grad_ori_mag_wide`].
pub(crate) fn grad_ori_mag(dx: &mut [f32], dy: &mut [f32], w: &[f32]) {
    let n = dx.len().min(dy.len()).min(w.len()) / LANES * LANES;
    let (dx, dy, w) = (&mut dx[..n], &mut dy[..n], &w[..n]);
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))]
    avx2::grad_ori_mag(dx, dy, w);
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    )))]
    grad_ori_mag_wide(dx, dy, w);
}

/// [`grad_ori_mag`] on `wide` vectors, 16 lanes a step (`dx`, `dy` and `w` of one length, a multiple of
/// [`LANES`]).
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")),
    allow(dead_code)
)]
pub(crate) fn grad_ori_mag_wide(dx: &mut [f32], dy: &mut [f32], w: &[f32]) {
    let ld = crate::simd::ld16;
    let n = dx.len().min(dy.len()).min(w.len()) / LANES * LANES;
    for i in (0..n).step_by(LANES) {
        let (x, y) = (ld(dx, i), ld(dy, i));
        dx[i..i + LANES].copy_from_slice(&fast_atan2_x16(y, x).to_array());
        let m = (x * x + y * y).sqrt() * ld(w, i).exp();
        dy[i..i + LANES].copy_from_slice(&m.to_array());
    }
}

/// The AVX2 + FMA form of [`grad_ori_mag`]: `fastAtan2`, `sqrt(x² + y²)` and `wide`'s `f32x16::exp` (a
/// range-reduced degree-7 polynomial with fused steps on FMA builds) written out on 8-lane vectors, instruction for
/// instruction as `wide` issues them, so every lane is bit-identical. `exp` is written only for its ordinary range
/// (arguments in [−87, 88], where `wide`'s overflow, underflow, subnormal and NaN selects change nothing and its
/// scale factor is 1.0); a 16-sample block with any argument outside it goes through [`grad_ori_mag_wide`].
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")))]
mod avx2 {
    use super::{EPS, LANES, P1, P3, P5, P7};
    use std::arch::x86_64::*;

    /// `wide`'s split of ln 2 for the range reduction of `exp`, written as `wide` writes it.
    #[allow(clippy::excessive_precision)]
    const LN2_HI: f32 = 0.693359375;
    #[allow(clippy::excessive_precision)]
    const LN2_LO: f32 = -2.12194440e-4;

    /// `fastAtan2(y, x)` and `sqrt(x² + y²)·exp(w)` of 8 lanes, `exp` for `w` in [−87, 88] only.
    #[inline(always)]
    fn ori_mag(x: __m256, y: __m256, w: __m256) -> (__m256, __m256) {
        // SAFETY: register-only AVX2/FMA intrinsics; this module is compiled only when the build enables both.
        unsafe {
            let s = |v: f32| _mm256_set1_ps(v);
            let abs = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
            let (ax, ay) = (_mm256_and_ps(x, abs), _mm256_and_ps(y, abs));
            let c = _mm256_div_ps(_mm256_min_ps(ax, ay), _mm256_add_ps(_mm256_max_ps(ax, ay), s(EPS)));
            let c2 = _mm256_mul_ps(c, c);
            let a = _mm256_add_ps(_mm256_mul_ps(s(P7), c2), s(P5));
            let a = _mm256_add_ps(_mm256_mul_ps(a, c2), s(P3));
            let a = _mm256_add_ps(_mm256_mul_ps(a, c2), s(P1));
            let a = _mm256_mul_ps(a, c);
            let zero = _mm256_setzero_ps();
            let a = _mm256_blendv_ps(_mm256_sub_ps(s(90.0), a), a, _mm256_cmp_ps::<_CMP_GE_OQ>(ax, ay));
            let a = _mm256_blendv_ps(a, _mm256_sub_ps(s(180.0), a), _mm256_cmp_ps::<_CMP_LT_OQ>(x, zero));
            let ori = _mm256_blendv_ps(a, _mm256_sub_ps(s(360.0), a), _mm256_cmp_ps::<_CMP_LT_OQ>(y, zero));
            // wide's f32x16::exp on its ordinary range.
            let r = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_ps(
                w,
                s(std::f32::consts::LOG2_E),
            ));
            let t = _mm256_fnmadd_ps(r, s(LN2_HI), w);
            let t = _mm256_fnmadd_ps(r, s(LN2_LO), t);
            let t2 = _mm256_mul_ps(t, t);
            let t4 = _mm256_mul_ps(t2, t2);
            let lo = _mm256_fmadd_ps(s(1.0 / 6.0), t, s(1.0 / 2.0));
            let mid = _mm256_fmadd_ps(s(1.0 / 120.0), t, s(1.0 / 24.0));
            let hi = _mm256_fmadd_ps(s(1.0 / 5040.0), t, s(1.0 / 720.0));
            let z = _mm256_fmadd_ps(mid, t2, _mm256_fmadd_ps(hi, t4, lo));
            let z = _mm256_fmadd_ps(z, _mm256_mul_ps(t, t), t);
            let n2 = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_castps_si256(_mm256_add_ps(
                r,
                s(127.0 + 8388608.0),
            ))));
            let e = _mm256_mul_ps(_mm256_add_ps(z, s(1.0)), n2);
            let m = _mm256_mul_ps(_mm256_sqrt_ps(_mm256_add_ps(_mm256_mul_ps(x, x), _mm256_mul_ps(y, y))), e);
            (ori, m)
        }
    }

    /// Whether all 8 lanes of `w` lie in [−87, 88] (false for NaN).
    #[inline(always)]
    fn in_range(w: __m256) -> bool {
        // SAFETY: register-only AVX intrinsics, enabled by this module's cfg.
        unsafe {
            let ok = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(w, _mm256_set1_ps(-87.0)),
                _mm256_cmp_ps::<_CMP_LE_OQ>(w, _mm256_set1_ps(88.0)),
            );
            _mm256_movemask_ps(ok) == 0xff
        }
    }

    /// The 16 samples of `dx`, `dy`, `w` (each exactly 16 long): results stored back into `dx` and `dy`; returns
    /// false (and writes nothing) when some `w` lies outside the range of [`ori_mag`]'s `exp`.
    #[inline(always)]
    fn block(dx: &mut [f32], dy: &mut [f32], w: &[f32]) -> bool {
        assert!(dx.len() == LANES && dy.len() == LANES && w.len() == LANES);
        let (pdx, pdy, pw) = (dx.as_mut_ptr(), dy.as_mut_ptr(), w.as_ptr());
        // SAFETY: each buffer holds 16 f32 (asserted above); unaligned 8-lane loads and stores at 0 and 8.
        unsafe {
            let (w0, w1) = (_mm256_loadu_ps(pw), _mm256_loadu_ps(pw.add(8)));
            if !(in_range(w0) && in_range(w1)) {
                return false;
            }
            let (x0, x1) = (_mm256_loadu_ps(pdx), _mm256_loadu_ps(pdx.add(8)));
            let (y0, y1) = (_mm256_loadu_ps(pdy), _mm256_loadu_ps(pdy.add(8)));
            let (o0, m0) = ori_mag(x0, y0, w0);
            let (o1, m1) = ori_mag(x1, y1, w1);
            _mm256_storeu_ps(pdx, o0);
            _mm256_storeu_ps(pdx.add(8), o1);
            _mm256_storeu_ps(pdy, m0);
            _mm256_storeu_ps(pdy.add(8), m1);
            true
        }
    }

    /// [`super::grad_ori_mag`] on slices of one length, a multiple of [`LANES`].
    pub(super) fn grad_ori_mag(dx: &mut [f32], dy: &mut [f32], w: &[f32]) {
        let n = dx.len().min(dy.len()).min(w.len()) / LANES * LANES;
        for i in (0..n).step_by(LANES) {
            let e = i + LANES;
            if !block(&mut dx[i..e], &mut dy[i..e], &w[i..e]) {
                super::grad_ori_mag_wide(&mut dx[i..e], &mut dy[i..e], &w[i..e]);
            }
        }
    }
}

/// A cache prefetch hint for the line holding `v` (no effect on results).
#[inline(always)]
pub(crate) fn prefetch_line(v: &f32) {
    crate::simd::prefetch::<{ crate::simd::HINT_T0 }>((v as *const f32).cast());
}

/// A write-intent prefetch of the cache line at address `a` (a hint: never faults, changes no value).
#[inline(always)]
pub(crate) fn prefetch_write(a: usize) {
    crate::simd::prefetch::<{ crate::simd::HINT_ET0 }>(a as *const u8);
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
    fn grad_ori_mag_equals_wide() {
        // Gradients of every sign (zeros, ties |x| = |y|, ±0.0), exponent arguments over the Gaussian windows' range
        // and a few blocks with arguments outside exp's ordinary range (the fallback), NaN included.
        let n = 64 * LANES;
        let mut seed = 3u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as f32 / (1u64 << 31) as f32
        };
        let mut x: Vec<f32> = (0..n).map(|i| if i % 7 == 0 { 0.0 } else { (next() - 0.5) * 300.0 }).collect();
        let mut y: Vec<f32> = (0..n).map(|i| if i % 11 == 0 { -0.0 } else { (next() - 0.5) * 300.0 }).collect();
        for i in (0..n).step_by(13) {
            y[i] = -x[i];
        }
        let mut w: Vec<f32> = (0..n).map(|_| -next() * 12.0).collect();
        for (k, v) in
            [(3, -90.0), (5 * LANES + 2, 88.5), (9 * LANES, f32::NAN), (20 * LANES + 15, -87.0), (21 * LANES, 88.0)]
        {
            w[k] = v;
        }
        let (mut x2, mut y2) = (x.clone(), y.clone());
        grad_ori_mag(&mut x, &mut y, &w);
        grad_ori_mag_wide(&mut x2, &mut y2, &w);
        for i in 0..n {
            assert_eq!(x[i].to_bits(), x2[i].to_bits(), "ori {i}");
            assert_eq!(y[i].to_bits(), y2[i].to_bits(), "mag {i} (w {})", w[i]);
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
