//! The exponential that OpenCV's `getGaussianKernel` evaluates (its software-double `exp`), reproduced so that
//! computed Gaussian kernels are bit-identical to cv2's rather than within a few ulp.
//!
//! ```text
//! exp(x) = 2^(x / ln 2),  split at 1/64 steps:
//!   y  = x · (64 · log2 e)                      (|x| ≥ 2048 is first clamped to ±3000 · 64)
//!   n  = round_half_even(y)
//!   f  = (y − n) / 64                           (|f| ≤ 1/128)
//!   exp(x) = 2^(n >> 6) · A · T[n mod 64] · P(f)
//!   T[j] = 2^(j/64), correctly rounded          (the table below; `table_is_exp2` checks it)
//!   P(f) = ((((a0 f + a1) f + a2) f + a3) f + a4) f + a5,  a_i = c_i / A
//! ```
//!
//! `c_i` are the coefficients of 2^f (1, ln 2, ln²2/2, …) as OpenCV stores them, and `A` is OpenCV's scaling
//! constant: dividing each coefficient by `A` and multiplying by `A` again is part of the observable result (it
//! moves the last bit), so it is kept. Every step is one IEEE double operation in the order given, which is what
//! OpenCV's software doubles compute. Libm's `exp` differs from this by up to 1 ulp, which after the kernel's sum
//! and normalisation gave kernels up to 4 ulp away from cv2's.

/// `2^(j/64)` for `j in 0..64`, correctly rounded to f64 (computed with 60-digit decimal arithmetic).
const EXP2_64THS: [u64; 64] = [
    0x3ff0000000000000,
    0x3ff02c9a3e778061,
    0x3ff059b0d3158574,
    0x3ff0874518759bc8,
    0x3ff0b5586cf9890f,
    0x3ff0e3ec32d3d1a2,
    0x3ff11301d0125b51,
    0x3ff1429aaea92de0,
    0x3ff172b83c7d517b,
    0x3ff1a35beb6fcb75,
    0x3ff1d4873168b9aa,
    0x3ff2063b88628cd6,
    0x3ff2387a6e756238,
    0x3ff26b4565e27cdd,
    0x3ff29e9df51fdee1,
    0x3ff2d285a6e4030b,
    0x3ff306fe0a31b715,
    0x3ff33c08b26416ff,
    0x3ff371a7373aa9cb,
    0x3ff3a7db34e59ff7,
    0x3ff3dea64c123422,
    0x3ff4160a21f72e2a,
    0x3ff44e086061892d,
    0x3ff486a2b5c13cd0,
    0x3ff4bfdad5362a27,
    0x3ff4f9b2769d2ca7,
    0x3ff5342b569d4f82,
    0x3ff56f4736b527da,
    0x3ff5ab07dd485429,
    0x3ff5e76f15ad2148,
    0x3ff6247eb03a5585,
    0x3ff6623882552225,
    0x3ff6a09e667f3bcd,
    0x3ff6dfb23c651a2f,
    0x3ff71f75e8ec5f74,
    0x3ff75feb564267c9,
    0x3ff7a11473eb0187,
    0x3ff7e2f336cf4e62,
    0x3ff82589994cce13,
    0x3ff868d99b4492ed,
    0x3ff8ace5422aa0db,
    0x3ff8f1ae99157736,
    0x3ff93737b0cdc5e5,
    0x3ff97d829fde4e50,
    0x3ff9c49182a3f090,
    0x3ffa0c667b5de565,
    0x3ffa5503b23e255d,
    0x3ffa9e6b5579fdbf,
    0x3ffae89f995ad3ad,
    0x3ffb33a2b84f15fb,
    0x3ffb7f76f2fb5e47,
    0x3ffbcc1e904bc1d2,
    0x3ffc199bdd85529c,
    0x3ffc67f12e57d14b,
    0x3ffcb720dcef9069,
    0x3ffd072d4a07897c,
    0x3ffd5818dcfba487,
    0x3ffda9e603db3285,
    0x3ffdfc97337b9b5f,
    0x3ffe502ee78b3ff6,
    0x3ffea4afa2a490da,
    0x3ffefa1bee615a27,
    0x3fff50765b6e4540,
    0x3fffa7c1819e90d8,
];

const POLY_SCALE: u64 = 0x3f83ce0f3e46f431;
const LN2: u64 = 0x3fe62e42fefa39f1;
const C3: u64 = 0x3fcebfbdff82a45a;
const C2: u64 = 0x3fac6b08d81fec75;
const C1: u64 = 0x3f83b2a72b4f3cd3;
const C0: u64 = 0x3f55e7aa1566c2a4;
const LOG2E: u64 = 0x3ff71547652b82fe;

/// OpenCV's software-double `exp(x)` (see the module doc).
pub(crate) fn soft_exp(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x.is_infinite() {
        return if x > 0.0 { x } else { 0.0 };
    }
    let a = f64::from_bits(POLY_SCALE);
    let a5 = 1.0 / a;
    let a4 = f64::from_bits(LN2) / a;
    let a3 = f64::from_bits(C3) / a;
    let a2 = f64::from_bits(C2) / a;
    let a1 = f64::from_bits(C1) / a;
    let a0 = f64::from_bits(C0) / a;
    let prescale = f64::from_bits(LOG2E) * 64.0;
    let biased_exp = (x.to_bits() >> 52) & 0x7ff;
    let y = if biased_exp > 1023 + 10 { 3000.0 * 64.0 * x.signum() } else { x * prescale };
    let n = y.round_ties_even();
    let ni = n as i64;
    let e = ((ni >> 6) + 1023).clamp(0, 2047) as u64;
    let pow2 = f64::from_bits(e << 52);
    let f = (y - n) * (1.0 / 64.0);
    let p = ((((a0 * f + a1) * f + a2) * f + a3) * f + a4) * f + a5;
    pow2 * a * f64::from_bits(EXP2_64THS[(ni & 63) as usize]) * p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_exp2() {
        // glibc's exp2 is correctly rounded at these 64 points (checked against 60-digit decimals when the table was
        // made); on a libm that is not, this test reports which entry differs.
        for (j, &bits) in EXP2_64THS.iter().enumerate() {
            assert_eq!(f64::from_bits(bits), (j as f64 / 64.0).exp2(), "entry {j}");
        }
    }

    #[test]
    fn close_to_libm_and_exact_at_zero() {
        assert_eq!(soft_exp(0.0), 1.0);
        assert_eq!(soft_exp(f64::NEG_INFINITY), 0.0);
        assert!(soft_exp(f64::NAN).is_nan());
        for i in -2000..=700 {
            let x = i as f64 * 0.37 / 3.0;
            let (a, b) = (soft_exp(x), x.exp());
            // Tolerance: the polynomial on |f| ≤ 1/128 is accurate to ~1e-15 relative; the rounding of y = x·64·log2e
            // adds up to ~1.1e-16·|x| relative (measured 1.4e-14 at x = −246.5).
            assert!(((a - b) / b).abs() < 4e-15 + 2e-16 * x.abs(), "x = {x}: {a} vs {b}");
        }
    }
}
