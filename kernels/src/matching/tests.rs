use super::dist::{self, LANES};
use super::*;
use crate::image::Image;
use crate::par::with_threads;
use crate::test_util::noise;

fn img_f32(w: usize, h: usize, seed: u64, levels: u8) -> Image<f32> {
    let n = noise(w * h, seed);
    Image::from_vec(w, h, n.into_iter().map(|v| f32::from(v % levels)).collect()).unwrap()
}

fn scalar(q: &Image<f32>, t: &Image<f32>, k: usize, norm: Norm) -> Vec<Vec<DMatch>> {
    dist::knn_scalar_f32(q.as_slice(), t.as_slice(), q.width(), k, norm)
        .into_iter()
        .enumerate()
        .map(|(i, b)| b.into_matches(i))
        .collect()
}

/// Brute force with a full sort: the definition (stable sort by distance, so ties keep the lower train index).
fn reference(q: &Image<f32>, t: &Image<f32>, k: usize, norm: Norm) -> Vec<Vec<DMatch>> {
    (0..q.height())
        .map(|i| {
            let mut all: Vec<DMatch> = (0..t.height())
                .map(|j| {
                    let s: f64 = q
                        .row(i)
                        .iter()
                        .zip(t.row(j))
                        .map(|(a, b)| {
                            let d = f64::from(a - b);
                            if norm == Norm::L1 { d.abs() } else { d * d }
                        })
                        .sum();
                    let d = if norm == Norm::L1 { s as f32 } else { (s as f32).sqrt() };
                    DMatch { query: i, train: j, distance: d }
                })
                .collect();
            all.sort_by(|a, b| a.distance.total_cmp(&b.distance));
            all.truncate(k);
            all
        })
        .collect()
}

#[test]
fn simd_equals_scalar_and_reference_on_integer_descriptors() {
    // Integer values: every sum is exact, so SIMD, scalar and the f64 reference agree exactly (ties included:
    // values in 0..4 make many equal distances).
    for w in 1..=3 * LANES + 3 {
        for (nq, nt) in [(1, 1), (3, 5), (5, 2), (9, 7)] {
            let q = img_f32(w, nq, w as u64 * 31 + nq as u64, 4);
            let t = img_f32(w, nt, w as u64 * 17 + nt as u64 + 1000, 4);
            for norm in [Norm::L2, Norm::L1] {
                for k in [1, 2, 3, 8] {
                    let m = BfMatcher::new(norm, false);
                    let got = m.knn_match(q.view(), t.view(), k).unwrap();
                    assert_eq!(got, scalar(&q, &t, k, norm), "w {w} nq {nq} nt {nt} {norm:?} k {k}");
                    assert_eq!(got, reference(&q, &t, k, norm), "w {w} nq {nq} nt {nt} {norm:?} k {k}");
                }
            }
        }
    }
}

#[test]
fn simd_close_to_scalar_on_general_floats() {
    let w = 128;
    let mk = |h: usize, seed: u64| {
        let n = noise(w * h, seed);
        Image::from_vec(w, h, n.into_iter().map(|v| f32::from(v) * 0.0137 - 1.1).collect()).unwrap()
    };
    let (q, t) = (mk(37, 5), mk(301, 6));
    for norm in [Norm::L2, Norm::L1] {
        let got = BfMatcher::new(norm, false).knn_match(q.view(), t.view(), 2).unwrap();
        let want = scalar(&q, &t, 2, norm);
        for (g, w) in got.iter().zip(&want) {
            for (a, b) in g.iter().zip(w) {
                assert!((a.distance - b.distance).abs() <= 1e-5 * b.distance, "{a:?} {b:?}");
                assert_eq!(a.train, b.train, "random floats have no near-ties at this scale");
            }
        }
    }
}

/// `v`'s rows packed `wp` floats apart (zero padding) into a row count the SIMD paths accept.
fn pack(v: &Image<f32>, wp: usize) -> Vec<f32> {
    let rows = v.height().div_ceil(dist::ROW_MULTIPLE) * dist::ROW_MULTIPLE;
    let mut out = vec![0f32; rows * wp];
    for y in 0..v.height() {
        out[y * wp..y * wp + v.width()].copy_from_slice(v.row(y));
    }
    out
}

/// The build's SIMD path equals the generic `wide` tile loop bit for bit: on AVX2 + FMA builds this compares the
/// intrinsics loop of `dist/avx2.rs` with the `f32x8` loop it replaced, on general floats (where the summation
/// order shows in the low bits), over every width 1..=3·LANES+3, an odd query count past one band, and train
/// counts that end inside a tile and past one cache chunk.
#[test]
fn simd_path_equals_wide_tile_bit_for_bit() {
    let bits = |b: &[dist::KBest]| -> Vec<(Vec<u32>, Vec<usize>)> {
        b.iter().map(|b| (b.dist.iter().map(|d| d.to_bits()).collect(), b.idx.clone())).collect()
    };
    for w in 1..=3 * LANES + 3 {
        let wp = w.div_ceil(LANES) * LANES;
        for (nq, nt) in [(1, 1), (3, 5), (35, 7), (4, 263)] {
            let mk = |h: usize, seed: u64| {
                let n = noise(w * h, seed);
                Image::from_vec(w, h, n.into_iter().map(|v| f32::from(v) * 0.0137 - 1.1).collect()).unwrap()
            };
            let (q, t) = (mk(nq, w as u64 * 3 + 1), mk(nt, w as u64 * 5 + 2));
            let (pq, pt) = (pack(&q, wp), pack(&t, wp));
            for norm in [Norm::L2, Norm::L1] {
                for k in [1, 2, 3] {
                    let got = dist::knn_simd_f32(&pq, &pt, wp, nq, nt, k, norm);
                    let want = dist::wide_tile::knn_simd_f32(&pq, &pt, wp, nq, nt, k, norm);
                    assert_eq!(bits(&got), bits(&want), "w {w} nq {nq} nt {nt} {norm:?} k {k}");
                }
            }
        }
    }
}

/// Whether this build has the exact integer path (AVX2 + FMA without AVX-512).
const INT_PATH: bool =
    cfg!(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")));

/// The exact integer path (taken on AVX2 builds when every value is an integer and the spread keeps the sums
/// exact) equals the `f32` SIMD path and the scalar oracle bit for bit: every width 1..=51 (the `i16` tile has 16
/// lanes), negative values far from zero, and spreads at the guard's limit, where the squared sums come within
/// one of 2²⁴ (an `i16`/`i32` overflow or an inexact `f32` sum would show).
#[test]
fn exact_integer_path_equals_f32_path_and_scalar() {
    let lists = |b: Vec<dist::KBest>| -> Vec<Vec<DMatch>> {
        b.into_iter().enumerate().map(|(i, b)| b.into_matches(i)).collect()
    };
    for w in 1..=51usize {
        // The largest spread the L2 guard accepts, and an offset that puts the values below zero.
        let r_max = (((1u32 << 24) - 1) as f64 / w as f64).sqrt() as u32;
        for (r, off) in [(3u32, 0.0f32), (255, 0.0), (r_max, -1.0e6), (r_max.min(300), 12345.0)] {
            let (nq, nt) = (7, 37);
            // Values are mostly 0 or r (sums near the bound), with some in between.
            let mk = |h: usize, seed: u64| {
                let n = noise(w * h, seed);
                let v = n.into_iter().map(|b| match b % 4 {
                    0 => 0.0,
                    1 => r as f32,
                    _ => f32::from(b) % (r as f32 + 1.0),
                });
                Image::from_vec(w, h, v.map(|x| x + off).collect()).unwrap()
            };
            let (q, t) = (mk(nq, w as u64 * 7 + u64::from(r)), mk(nt, w as u64 * 11 + u64::from(r) + 1));
            let wp = w.div_ceil(LANES) * LANES;
            for norm in [Norm::L2, Norm::L1] {
                for k in [1, 2] {
                    let Some(exact) = dist::knn_exact_int(q.view(), t.view(), k, norm) else {
                        if INT_PATH {
                            panic!("w {w} r {r}: the integer path must take these values");
                        }
                        continue;
                    };
                    let exact = lists(exact);
                    let simd = lists(dist::knn_simd_f32(&pack(&q, wp), &pack(&t, wp), wp, nq, nt, k, norm));
                    assert_eq!(exact, simd, "w {w} r {r} off {off} {norm:?} k {k}");
                    assert_eq!(exact, scalar(&q, &t, k, norm), "w {w} r {r} off {off} {norm:?} k {k}");
                }
            }
        }
    }
    // Outside the guard: a non-integer value, or a spread one past the limit.
    let q = img_f32(128, 4, 1, 200);
    let mut t = img_f32(128, 4, 2, 200);
    assert_eq!(dist::knn_exact_int(q.view(), t.view(), 1, Norm::L2).is_some(), INT_PATH);
    t.row_mut(1)[3] = 0.5;
    assert!(dist::knn_exact_int(q.view(), t.view(), 1, Norm::L2).is_none());
    t.row_mut(1)[3] = 363.0; // 128 · 363² > 2²⁴ (the values start at 0)
    assert!(dist::knn_exact_int(q.view(), t.view(), 1, Norm::L2).is_none());
}

#[test]
fn strided_views_and_threads_give_the_same_result() {
    let (w, nq, nt) = (40, 70, 150);
    let q = img_f32(w, nq, 1, 16);
    let t = img_f32(w, nt, 2, 16);
    // The same descriptors inside wider buffers (stride 47, offset 3).
    let widen = |img: &Image<f32>| {
        let mut buf = vec![-7.0f32; 3 + img.height() * 47];
        for y in 0..img.height() {
            buf[3 + y * 47..3 + y * 47 + w].copy_from_slice(img.row(y));
        }
        buf
    };
    let (bq, bt) = (widen(&q), widen(&t));
    let vq = ImageView::new(&bq[3..], w, nq, 47).unwrap();
    let vt = ImageView::new(&bt[3..], w, nt, 47).unwrap();
    let m = BfMatcher::default();
    let one = with_threads(1, || m.knn_match(q.view(), t.view(), 2).unwrap());
    let three = with_threads(3, || m.knn_match(vq, vt, 2).unwrap());
    assert_eq!(one, three);
}

#[test]
fn hamming_matches_popcount_reference_with_ties() {
    for w in [1usize, 7, 8, 9, 32, 33] {
        let q = Image::from_vec(w, 13, noise(w * 13, w as u64)).unwrap();
        let t = Image::from_vec(w, 40, noise(w * 40, w as u64 + 99)).unwrap();
        let got = BfMatcher::new(Norm::Hamming, false).knn_match(q.view(), t.view(), 3).unwrap();
        for (i, list) in got.iter().enumerate() {
            let mut all: Vec<(u32, usize)> =
                (0..40).map(|j| (q.row(i).iter().zip(t.row(j)).map(|(a, b)| (a ^ b).count_ones()).sum(), j)).collect();
            all.sort(); // by distance, then by train index: OpenCV's tie rule
            let want: Vec<(f32, usize)> = all[..3].iter().map(|&(d, j)| (d as f32, j)).collect();
            let have: Vec<(f32, usize)> = list.iter().map(|m| (m.distance, m.train)).collect();
            assert_eq!(have, want, "w {w} query {i}");
        }
    }
}

#[test]
fn u8_descriptors_under_l2_equal_their_f32_values() {
    let q = Image::from_vec(128, 9, noise(128 * 9, 3)).unwrap();
    let t = Image::from_vec(128, 21, noise(128 * 21, 4)).unwrap();
    let m = BfMatcher::default();
    let a = m.knn_match(q.view(), t.view(), 2).unwrap();
    let b = m.knn_match(q.map(f32::from).view(), t.map(f32::from).view(), 2).unwrap();
    assert_eq!(a, b);
}

#[test]
fn k_larger_than_train_set_gives_every_train_row() {
    let q = img_f32(8, 2, 1, 50);
    let t = img_f32(8, 3, 2, 50);
    let got = BfMatcher::default().knn_match(q.view(), t.view(), 5).unwrap();
    assert!(got.iter().all(|l| l.len() == 3));
    assert!(got.iter().all(|l| l.windows(2).all(|p| p[0].distance <= p[1].distance)));
}

#[test]
fn cross_check_keeps_mutual_nearest_pairs() {
    // q0 ↔ t0 mutual; q1's nearest is t0 too (but t0 prefers q0): dropped; q2 ↔ t2 mutual.
    let q = [0.0f32, 1.0, 10.0];
    let t = [0.0f32, 30.0, 10.5];
    let (vq, vt) = (ImageView::from_slice(&q, 1, 3).unwrap(), ImageView::from_slice(&t, 1, 3).unwrap());
    let m = BfMatcher::new(Norm::L2, true);
    let got = m.match_(vq, vt).unwrap();
    let pairs: Vec<(usize, usize)> = got.iter().map(|m| (m.query, m.train)).collect();
    assert_eq!(pairs, vec![(0, 0), (2, 2)]);
    let knn = m.knn_match(vq, vt, 1).unwrap();
    assert_eq!(knn.iter().map(Vec::len).collect::<Vec<_>>(), vec![1, 0, 1]);
    assert!(m.knn_match(vq, vt, 2).is_err());
}

#[test]
fn ratio_test_keeps_distinctive_matches() {
    let mk = |d0, d1| vec![DMatch { query: 0, train: 0, distance: d0 }, DMatch { query: 0, train: 1, distance: d1 }];
    let knn = vec![mk(1.0, 2.0), mk(3.0, 4.0), mk(3.0, 4.0), vec![DMatch { query: 3, train: 0, distance: 0.0 }]];
    assert_eq!(ratio_test(&knn, 0.75).unwrap().len(), 1);
    // 3 < 0.75·4 is false (equal): strict comparison, as in OpenCV's samples.
    assert_eq!(ratio_test(&knn, 0.76).unwrap().len(), 3);
    for bad in [0.0, -1.0, 1.5, f64::NAN] {
        assert!(ratio_test(&knn, bad).is_err());
    }
}

#[test]
fn bad_input_is_an_error() {
    let q = img_f32(8, 4, 1, 9);
    let t = img_f32(9, 4, 2, 9);
    let m = BfMatcher::default();
    // Different widths.
    let e = m.knn_match(q.view(), t.view(), 1).unwrap_err();
    assert!(e.to_string().contains("same length"), "{e}");
    // Empty sets.
    let empty: Image<f32> = Image::new(8, 0);
    assert!(m.knn_match(empty.view(), q.view(), 1).is_err());
    assert!(m.match_(q.view(), empty.view()).is_err());
    // k = 0.
    assert!(m.knn_match(q.view(), q.view(), 0).is_err());
    // Non-finite values.
    let mut nan = q.clone();
    nan.row_mut(2)[5] = f32::NAN;
    let e = m.knn_match(q.view(), nan.view(), 1).unwrap_err();
    assert!(e.to_string().contains("train descriptor 2, element 5"), "{e}");
    let mut inf = q.clone();
    inf.row_mut(0)[0] = f32::INFINITY;
    assert!(m.match_(inf.view(), q.view()).is_err());
    // Hamming on floats.
    assert!(BfMatcher::new(Norm::Hamming, false).match_(q.view(), q.view()).is_err());
}
