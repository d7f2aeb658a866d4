//! Tests of good-features-to-track: fast candidates == oracle (exact), grid == brute force, order, errors,
//! parallel == sequential.

use super::*;
use crate::features::gftt_nms;
use crate::{Image, par};

fn noise(len: usize, seed: u64, levels: u64) -> Vec<f32> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            // Few levels, so that plateaus (equal neighbours) and ties occur; some negative values too.
            ((s >> 33) % levels) as f32 - 2.0
        })
        .collect()
}

#[test]
fn fast_candidates_equal_oracle_exactly() {
    for w in 1..=3 * 16 + 3 {
        for h in 1..=5 {
            let stride = w + 3;
            let buf = noise(stride * h + 1, (w * 17 + h) as u64, 6);
            let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
            let mbuf: Vec<u8> = (0..stride * h).map(|i| u8::from(i % 5 != 0)).collect();
            let m = ImageView::new(&mbuf, w, h, stride).unwrap();
            for thr in [-1.5f32, 0.0, 1.0, 2.5] {
                for mask in [None, Some(m)] {
                    let a = gftt_nms::candidates_scalar(v, mask, thr);
                    let b = gftt_nms::candidates_fast(v, mask, thr);
                    assert_eq!(a, b, "{w}×{h} thr {thr} mask {}", mask.is_some());
                }
            }
        }
    }
}

/// O(n²) reference of the minimum-distance walk.
fn brute_force(cands: &[(f32, usize)], w: usize, params: &GfttParams) -> Vec<(f32, f32)> {
    let mut kept: Vec<(f32, f32)> = Vec::new();
    for &(_, i) in cands {
        let (x, y) = ((i % w) as f32, (i / w) as f32);
        let md2 = params.min_distance * params.min_distance;
        if params.min_distance < 1.0
            || kept.iter().all(|&(px, py)| f64::from((x - px) * (x - px) + (y - py) * (y - py)) >= md2)
        {
            kept.push((x, y));
            if params.max_corners > 0 && kept.len() == params.max_corners as usize {
                break;
            }
        }
    }
    kept
}

#[test]
fn grid_walk_equals_brute_force_and_order_is_total() {
    let (w, h) = (83, 61);
    let buf = noise(w * h, 7, 40);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    for md in [0.0, 0.5, 1.0, 1.4, 2.5, 3.0, 7.0, 20.0] {
        for maxc in [0, 1, 10, 100] {
            let p = GfttParams { max_corners: maxc, quality_level: 0.05, min_distance: md, ..Default::default() };
            let got = select_corners(v, None, &p).unwrap();
            let thr = (f64::from(37.0f32) * 0.05) as f32;
            let mut c = gftt_nms::candidates_scalar(v, None, thr);
            c.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap().then(b.1.cmp(&a.1)));
            let want = brute_force(&c, w, &p);
            let got_xy: Vec<_> = got.iter().map(|c| (c.x, c.y)).collect();
            assert_eq!(got_xy, want, "min_distance {md} max_corners {maxc}");
            // Ties: equal responses come in descending raster order.
            for pair in got.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                assert!(a.response > b.response || (a.response == b.response && (a.y, a.x) > (b.y, b.x)));
            }
        }
    }
}

#[test]
fn threshold_is_strict_and_in_f32() {
    // max = 1, quality 0.5 → thr 0.5: a value of exactly 0.5 is dropped, 0.50000006 is kept.
    let mut r = Image::<f32>::new(9, 5);
    r.row_mut(2)[2] = 1.0;
    r.row_mut(2)[4] = 0.5;
    r.row_mut(2)[6] = 0.500_000_06;
    let p = GfttParams { quality_level: 0.5, min_distance: 0.0, ..Default::default() };
    let c = select_corners(r.view(), None, &p).unwrap();
    assert_eq!(c.iter().map(|c| c.x).collect::<Vec<_>>(), [2.0, 6.0]);
    // The frame is never a candidate, and the mask limits the maximum.
    let mut r = Image::<f32>::new(6, 6);
    r.row_mut(0)[3] = 9.0;
    r.row_mut(3)[3] = 1.0;
    r.row_mut(3)[1] = 0.2;
    let p = GfttParams { quality_level: 0.5, ..Default::default() };
    let mut m = Image::<u8>::filled(6, 6, 1);
    m.row_mut(0)[3] = 0; // max over the mask is 1 → thr 0.5: only (3, 3)
    let c = select_corners(r.view(), Some(m.view()), &p).unwrap();
    assert_eq!(c.iter().map(|c| (c.x, c.y)).collect::<Vec<_>>(), [(3.0, 3.0)]);
    m.row_mut(3)[3] = 0; // max over the mask is 0.2 → thr 0.1: (1, 3)
    let c = select_corners(r.view(), Some(m.view()), &p).unwrap();
    assert_eq!(c.iter().map(|c| (c.x, c.y)).collect::<Vec<_>>(), [(1.0, 3.0)]);
    // Unmasked, the frame pixel sets the maximum (9 → thr 4.5) though it can never be a corner itself.
    assert!(select_corners(r.view(), None, &p).unwrap().is_empty());
}

#[test]
fn parallel_equals_sequential() {
    let (w, h) = (640, 480);
    let img: Vec<u8> = noise(w * h, 3, 256).iter().map(|&v| (v + 2.0) as u8).collect();
    let v = ImageView::from_slice(&img, w, h).unwrap();
    for harris in [false, true] {
        let p = GfttParams { max_corners: 0, min_distance: 3.0, use_harris: harris, ..Default::default() };
        let a = par::with_threads(1, || good_features_to_track(v, None, &p).unwrap());
        let b = par::with_threads(3, || good_features_to_track(v, None, &p).unwrap());
        assert!(!a.is_empty());
        assert_eq!(a, b);
    }
}

#[test]
fn invalid_input_is_an_error() {
    let img = Image::<u8>::new(8, 8);
    let v = img.view();
    let d = GfttParams::default();
    assert!(good_features_to_track(Image::<u8>::new(0, 3).view(), None, &d).is_err());
    for p in [
        GfttParams { max_corners: -1, ..d },
        GfttParams { quality_level: 0.0, ..d },
        GfttParams { quality_level: -0.1, ..d },
        GfttParams { quality_level: f64::NAN, ..d },
        GfttParams { min_distance: -1.0, ..d },
        GfttParams { min_distance: f64::INFINITY, ..d },
        GfttParams { k: f64::NAN, ..d },
        GfttParams { block_size: 0, ..d },
        GfttParams { gradient_size: 4, ..d },
    ] {
        assert!(good_features_to_track(v, None, &p).is_err(), "{p:?}");
    }
    let m = Image::<u8>::new(8, 7);
    assert!(good_features_to_track(v, Some(m.view()), &d).is_err());
    assert!(select_corners(Image::<f32>::new(8, 8).view(), Some(m.view()), &d).is_err());
    // Tiny images are fine and have no corners (the 1-px frame is excluded).
    for (w, h) in [(1, 1), (2, 5), (5, 2)] {
        assert!(good_features_to_track(Image::<u8>::new(w, h).view(), None, &d).unwrap().is_empty());
    }
}

#[test]
fn max_over_mask_skips_nan_and_handles_empty_masks() {
    for w in [1, 7, 8, 9, 17, 30] {
        let mut r = Image::<f32>::filled(w, 3, f32::NAN);
        assert_eq!(max_over_mask(r.view(), None), 0.0, "all NaN, w {w}");
        r.row_mut(1)[w - 1] = -3.0;
        assert_eq!(max_over_mask(r.view(), None), -3.0, "w {w}");
        r.row_mut(2)[0] = 2.5;
        assert_eq!(max_over_mask(r.view(), None), 2.5, "w {w}");
        let m = Image::<u8>::new(w, 3);
        assert_eq!(max_over_mask(r.view(), Some(m.view())), 0.0);
    }
}
