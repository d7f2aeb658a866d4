//! Unit tests of the SIFT pipeline (parity with OpenCV is in the golden tests).

use super::*;
use crate::par;

fn textured(w: usize, h: usize) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        let v =
            ((x as f64 * 0.37).sin() * (y as f64 * 0.23).cos() * 90.0 + 128.0 + ((x * 7 + y * 13) % 17) as f64) as i32;
        v.clamp(0, 255) as u8
    })
}

#[test]
fn bad_input_is_an_error() {
    assert!(Sift::new(SiftParams { nfeatures: -1, ..Default::default() }).is_err());
    assert!(Sift::new(SiftParams { sigma: 0.0, ..Default::default() }).is_err());
    assert!(Sift::new(SiftParams { sigma: f64::NAN, ..Default::default() }).is_err());
    assert!(Sift::new(SiftParams { sigma: 1e9, ..Default::default() }).is_err());
    assert!(Sift::new(SiftParams { sigma: MAX_SIGMA, ..Default::default() }).is_ok());
    assert!(Sift::new(SiftParams { n_octave_layers: 0, ..Default::default() }).is_err());
    let s = Sift::new(SiftParams::default()).unwrap();
    let empty = Image::<u8>::new(0, 10);
    assert!(matches!(s.detect(empty.view(), None), Err(Error::EmptyImage { .. })));
    let tiny = Image::<u8>::new(5, 40);
    assert!(matches!(s.detect(tiny.view(), None), Err(Error::ImageTooSmall { .. })));
    let img = textured(40, 30);
    let mask = Image::<u8>::new(30, 40);
    assert!(matches!(s.detect(img.view(), Some(mask.view())), Err(Error::SizeMismatch { .. })));
}

#[test]
fn results_do_not_depend_on_threads() {
    let img = textured(160, 120);
    let s = Sift::new(SiftParams::default()).unwrap();
    let a = par::with_threads(1, || s.detect_and_compute(img.view(), None).unwrap());
    let b = par::with_threads(3, || s.detect_and_compute(img.view(), None).unwrap());
    assert!(!a.0.is_empty());
    assert_eq!(a, b);
}

#[test]
fn compute_reproduces_detect_and_compute() {
    let img = textured(120, 100);
    let s = Sift::new(SiftParams::default()).unwrap();
    let (kps, desc) = s.detect_and_compute(img.view(), None).unwrap();
    let again = s.compute(img.view(), &kps).unwrap();
    assert_eq!(desc, again);
    for i in 0..desc.rows() {
        let n: f32 = desc.row(i).unwrap().iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((n - 512.0).abs() < 8.0, "norm {n}");
        assert!(desc.row(i).unwrap().iter().all(|v| v.fract() == 0.0));
    }
}

#[test]
fn nfeatures_keeps_the_strongest_and_mask_filters() {
    let img = textured(160, 120);
    let all = Sift::new(SiftParams::default()).unwrap().detect(img.view(), None).unwrap();
    let best = Sift::new(SiftParams { nfeatures: 10, ..Default::default() }).unwrap().detect(img.view(), None).unwrap();
    assert!(best.len() >= 10 && best.len() < all.len());
    let mut resp: Vec<f32> = all.iter().map(|k| k.response).collect();
    resp.sort_by(|a, b| b.partial_cmp(a).unwrap());
    assert!(best.iter().all(|k| k.response >= resp[9]));
    let mask = Image::from_fn(160, 120, |x, _| if x < 80 { 255u8 } else { 0 });
    let left = Sift::new(SiftParams::default()).unwrap().detect(img.view(), Some(mask.view())).unwrap();
    assert!(!left.is_empty() && left.len() < all.len());
    assert!(left.iter().all(|k| k.x + 0.5 < 80.0));
}

#[test]
fn kept_buffers_change_no_result() {
    // One Sift over images of two sizes, in turn, against a fresh Sift for each call; then the buffers are freed.
    let (big, small) = (textured(200, 150), textured(90, 70));
    let s = Sift::new(SiftParams::default()).unwrap();
    assert_eq!(s.buffered_bytes(), 0);
    for img in [&big, &small, &big, &big] {
        let fresh = Sift::new(SiftParams::default()).unwrap().detect_and_compute(img.view(), None).unwrap();
        assert_eq!(s.detect_and_compute(img.view(), None).unwrap(), fresh);
        assert!(s.buffered_bytes() > 0);
        assert_eq!(s.clone().buffered_bytes(), 0);
    }
    let kps = s.detect(big.view(), None).unwrap();
    let want = Sift::new(SiftParams::default()).unwrap().compute(big.view(), &kps).unwrap();
    assert_eq!(s.compute(big.view(), &kps).unwrap(), want);
    s.release_buffers();
    assert_eq!(s.buffered_bytes(), 0);
}
