//! Tests of the corner responses: fast == oracle (within a bound), parallel == sequential (bit-exact), errors.

use super::*;
use crate::features::corner_fused;
use crate::par;
use crate::test_util::noise;

/// Fast vs oracle. The bound is 4 f32 ulps of the largest value the terms of the response can take on this input:
/// with `G = scale · Σ|smooth| · Σ|deriv| · max|src|` (the largest possible |Dx|) and `M = 2·block²·G²` (the
/// largest possible A + C), the magnitude is `M²` for Harris and `M` for the min eigenvalue. Reason: the f32
/// Sobel sums carry an absolute error of a few ε·G (for f32 input; u8 sums are exact), the products and block sums
/// a relative error of a few ε, and both formulas cancel, so the error is absolute, proportional to those
/// magnitudes. A logic error (wrong tap, row, border) shows up as an O(1) fraction of them. Returns the worst
/// |Δ| / magnitude, in units of ε.
fn check_fast<T: CornerInput>(v: ImageView<'_, T>, spec: &CornerSpec, what: &str) -> f64 {
    let fast = corner_fused::response(v, spec);
    let sums = corner_scalar::block_sums(v, spec);
    let l1 = |t: &[f32]| t.iter().map(|v| f64::from(v.abs())).sum::<f64>();
    let max_src = v.rows().flat_map(|r| r.iter().map(|p| p.to_f64().abs())).fold(0.0, f64::max);
    let g = spec.scale * l1(&spec.taps.smooth) * l1(&spec.taps.deriv) * max_src;
    let m = 2.0 * (spec.block * spec.block) as f64 * g * g;
    let mag = match spec.response {
        Response::Harris(_) => m * m,
        Response::MinEig => m,
    }
    .max(1e-30);
    let mut worst = 0.0f64;
    for (i, s) in sums.iter().enumerate() {
        let want = corner_scalar::respond(spec.response, *s);
        let got = f64::from(fast.as_slice()[i]);
        let err = (got - want).abs() / mag / f64::from(f32::EPSILON);
        assert!(
            err <= 4.0, // tolerance: 4 ε of the magnitude above (measured worst: 0.11 ε)
            "{what}: pixel {} of {}×{}: got {got}, want {want}, Δ = {err:.1} ε·{mag:e}",
            i,
            v.width(),
            v.height()
        );
        worst = worst.max(err);
    }
    worst
}

const CASES: [(usize, i32); 9] = [(1, 3), (2, 3), (3, 3), (3, 1), (4, 5), (5, 7), (3, -1), (7, 3), (2, 1)];

#[test]
fn fast_equals_oracle_over_sizes_and_strides_u8() {
    let mut worst = 0.0f64;
    for &(block, ks) in &CASES {
        for border in
            [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(0.0), Border::Constant(37.0)]
        {
            for resp in [Response::Harris(0.04), Response::MinEig] {
                for w in 1..=3 * 8 + 3 {
                    for h in 1..=5 {
                        let stride = w + 5;
                        let buf = noise(stride * h + 3, (w * 131 + h * 7 + block) as u64);
                        let v = ImageView::new(&buf[3..], w, h, stride).unwrap();
                        let spec = CornerSpec::new("t", &v, block, ks, border, resp).unwrap();
                        worst = worst.max(check_fast(v, &spec, &format!("b{block} k{ks} {border:?} {resp:?}")));
                    }
                }
            }
        }
    }
    eprintln!("worst fast-vs-oracle error: {worst:.2} ε of the response's term magnitude");
}

#[test]
fn fast_equals_oracle_f32_and_tall_images() {
    for &(block, ks) in &CASES {
        for (w, h) in [(37, 41), (9, 23), (64, 12)] {
            let buf: Vec<f32> = noise(w * h, (w + h) as u64).iter().map(|&b| f32::from(b) / 255.0 - 0.3).collect();
            let v = ImageView::from_slice(&buf, w, h).unwrap();
            for resp in [Response::Harris(0.06), Response::MinEig] {
                let spec = CornerSpec::new("t", &v, block, ks, Border::Reflect101, resp).unwrap();
                check_fast(v, &spec, &format!("f32 b{block} k{ks} {w}×{h}"));
            }
        }
    }
}

#[test]
fn u8_equals_f32_over_255() {
    // OpenCV's 1/255 factor makes the u8 result equal the f32 result on src/255 (up to the rounding of src/255).
    let (w, h) = (40, 30);
    let b = noise(w * h, 5);
    let f: Vec<f32> = b.iter().map(|&v| f32::from(v) / 255.0).collect();
    let ru = corner_min_eigen_val(ImageView::from_slice(&b, w, h).unwrap(), 3, 3, Border::Reflect101).unwrap();
    let rf = corner_min_eigen_val(ImageView::from_slice(&f, w, h).unwrap(), 3, 3, Border::Reflect101).unwrap();
    let max = ru.as_slice().iter().fold(0.0f32, |m, v| m.max(v.abs()));
    for (a, b) in ru.as_slice().iter().zip(rf.as_slice()) {
        assert!((a - b).abs() <= 1e-5 * max, "{a} vs {b}"); // tolerance: a few f32 ulps of max|R|
    }
}

#[test]
fn parallel_equals_sequential_bit_exact() {
    let (w, h) = (700, 500);
    let buf = noise(w * h, 11);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    for (block, ks) in [(3, 3), (4, 5), (7, -1)] {
        let a = par::with_threads(1, || corner_harris(v, block, ks, 0.04, Border::Reflect101).unwrap());
        let b = par::with_threads(3, || corner_harris(v, block, ks, 0.04, Border::Reflect101).unwrap());
        assert!(a.as_slice().iter().zip(b.as_slice()).all(|(x, y)| x.to_bits() == y.to_bits()));
        let a = par::with_threads(1, || corner_min_eigen_val(v, block, ks, Border::Replicate).unwrap());
        let b = par::with_threads(3, || corner_min_eigen_val(v, block, ks, Border::Replicate).unwrap());
        assert!(a.as_slice().iter().zip(b.as_slice()).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

#[test]
fn band_start_does_not_matter() {
    let (w, h) = (45, 33);
    let buf = noise(w * h, 3);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    let spec = CornerSpec::new("t", &v, 4, 5, Border::Reflect101, Response::MinEig).unwrap();
    let full = corner_fused::response(v, &spec);
    for y0 in [0, 1, 2, 5, 17, 31] {
        let mut part = vec![0.0f32; (h - y0) * w];
        corner_fused::response_rows(v, &spec, y0..h, &mut part);
        assert_eq!(&full.as_slice()[y0 * w..], &part[..], "band from row {y0}");
    }
}

#[test]
fn sobel_taps_match_opencv() {
    assert_eq!(SobelTaps::new(5).smooth, [1.0, 4.0, 6.0, 4.0, 1.0]);
    assert_eq!(SobelTaps::new(5).deriv, [-1.0, -2.0, 0.0, 2.0, 1.0]);
    assert_eq!(SobelTaps::new(7).smooth, [1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0]);
    assert_eq!(SobelTaps::new(7).deriv, [-1.0, -4.0, -5.0, 0.0, 5.0, 4.0, 1.0]);
    assert_eq!(SobelTaps::new(1).smooth, [1.0]);
    assert_eq!(SobelTaps::new(-1).smooth, [3.0, 10.0, 3.0]);
}

#[test]
fn invalid_input_is_an_error() {
    let img = Image::<u8>::new(8, 8);
    let v = img.view();
    assert!(corner_harris(Image::<u8>::new(0, 5).view(), 3, 3, 0.04, Border::Reflect101).is_err());
    assert!(corner_harris(v, 0, 3, 0.04, Border::Reflect101).is_err());
    for ks in [0, 2, 4, -2, -3, 33] {
        assert!(corner_harris(v, 3, ks, 0.04, Border::Reflect101).is_err(), "ksize {ks}");
        assert!(corner_min_eigen_val(v, 3, ks, Border::Reflect101).is_err(), "ksize {ks}");
    }
    assert!(corner_harris(v, 3, 3, f64::NAN, Border::Reflect101).is_err());
    assert!(corner_harris(v, 3, 3, f64::INFINITY, Border::Reflect101).is_err());
    assert!(corner_min_eigen_val(v, 3, 3, Border::Constant(f64::NAN)).is_err());
    assert!(corner_min_eigen_val(v, usize::MAX, 3, Border::Reflect101).is_err());
    // Constant images have no gradient: the responses are exactly 0.
    let r = corner_min_eigen_val(Image::filled(9, 4, 77u8).view(), 3, 3, Border::Reflect101).unwrap();
    assert!(r.as_slice().iter().all(|&v| v == 0.0));
}

#[test]
fn exact_path_eligibility_and_band_start() {
    let img = Image::<u8>::new(8, 8);
    let v = img.view();
    let spec = |block, ks, border| CornerSpec::new("t", &v, block, ks, border, Response::MinEig).unwrap();
    let ok = |s: &CornerSpec| crate::features::corner_exact::eligible::<u8>(s);
    // ksize 3: 1020² · block² < 2^24 up to block 4; ksize 1: up to 16; Scharr (max |Dx| 4080): block 1 only.
    assert!(ok(&spec(3, 3, Border::Reflect101)) && ok(&spec(4, 3, Border::Reflect101)));
    assert!(!ok(&spec(5, 3, Border::Reflect101)) && !ok(&spec(3, 5, Border::Reflect101)));
    assert!(ok(&spec(16, 1, Border::Reflect101)) && !ok(&spec(17, 1, Border::Reflect101)));
    assert!(ok(&spec(1, -1, Border::Replicate)) && !ok(&spec(2, -1, Border::Replicate)));
    assert!(ok(&spec(3, 3, Border::Constant(37.0))) && !ok(&spec(3, 3, Border::Constant(0.5))));
    assert!(!ok(&spec(3, 3, Border::Constant(256.0))) && !ok(&spec(3, 3, Border::Constant(-1.0))));
    let f = Image::<f32>::new(8, 8);
    let fs = CornerSpec::new("t", &f.view(), 3, 3, Border::Reflect101, Response::MinEig).unwrap();
    assert!(!crate::features::corner_exact::eligible::<f32>(&fs));
    // The exact path gives the same rows wherever a band starts.
    let (w, h) = (45, 33);
    let buf = noise(w * h, 9);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    for (block, ks) in [(3, 3), (4, 3), (2, 1)] {
        let spec = CornerSpec::new("t", &v, block, ks, Border::Reflect, Response::Harris(0.04)).unwrap();
        let full = corner_fused::response(v, &spec);
        for y0 in [0, 1, 2, 5, 17, 31] {
            let mut part = vec![0.0f32; (h - y0) * w];
            corner_fused::response_rows(v, &spec, y0..h, &mut part);
            assert_eq!(&full.as_slice()[y0 * w..], &part[..], "b{block} k{ks}: band from row {y0}");
        }
    }
}
