use super::*;

fn pair(w: usize, h: usize, shift: usize) -> (Image<u8>, Image<u8>) {
    // A textured synthetic scene: seeded noise, the right view shifted by `shift` px.
    let mut s = 0x2545_f491_u32;
    let base = Image::<u8>::from_fn(w + shift, h, |_, _| {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s >> 24) as u8
    });
    let left = Image::from_fn(w, h, |x, y| base.get(x, y).unwrap());
    let right = Image::from_fn(w, h, |x, y| base.get(x + shift, y).unwrap());
    (left, right)
}

#[test]
fn finds_a_known_shift() {
    let (l, r) = pair(120, 60, 7);
    let p = StereoBmParams { num_disparities: 16, block_size: 9, ..Default::default() };
    let d = stereo_bm(l.view(), r.view(), &p).unwrap();
    let roi = valid_disparity_roi(120, 60, 0, 16, 9).unwrap();
    let inner = d.get(roi.x + 10, 30).unwrap();
    assert_eq!(inner, 7 * 16);
}

#[test]
fn bands_do_not_change_the_result() {
    let (l, r) = pair(150, 77, 5);
    for p in [
        StereoBmParams { num_disparities: 32, block_size: 7, disp12_max_diff: 1, ..Default::default() },
        StereoBmParams { num_disparities: 16, block_size: 25, pre_filter_cap: 40, ..Default::default() },
    ] {
        let one = stereo_bm_bands(l.view(), r.view(), &p, 1).unwrap();
        for bands in [2, 3, 7, 64] {
            assert_eq!(stereo_bm_bands(l.view(), r.view(), &p, bands).unwrap(), one, "bands {bands}");
        }
    }
}

#[test]
fn bad_input_is_an_error() {
    let (l, r) = pair(120, 60, 3);
    let ok = StereoBmParams { num_disparities: 16, block_size: 9, ..Default::default() };
    // different sizes
    let small = Image::<u8>::new(119, 60);
    assert!(stereo_bm(l.view(), small.view(), &ok).is_err());
    // empty
    let e = Image::<u8>::new(0, 0);
    assert!(stereo_bm(e.view(), e.view(), &ok).is_err());
    let cases = [
        StereoBmParams { num_disparities: 0, ..ok.clone() },
        StereoBmParams { num_disparities: 24, ..ok.clone() },
        StereoBmParams { num_disparities: -16, ..ok.clone() },
        StereoBmParams { block_size: 8, ..ok.clone() },
        StereoBmParams { block_size: 3, ..ok.clone() },
        StereoBmParams { block_size: 61, ..ok.clone() },
        StereoBmParams { block_size: 257, ..ok.clone() },
        StereoBmParams { pre_filter_cap: 0, ..ok.clone() },
        StereoBmParams { pre_filter_cap: 64, ..ok.clone() },
        StereoBmParams { pre_filter_size: 4, ..ok.clone() },
        StereoBmParams { texture_threshold: -1, ..ok.clone() },
        StereoBmParams { uniqueness_ratio: -1, ..ok.clone() },
        // narrower than the disparity range plus the block
        StereoBmParams { num_disparities: 112, block_size: 15, ..ok.clone() },
    ];
    for p in cases {
        assert!(stereo_bm(l.view(), r.view(), &p).is_err(), "{p:?}");
    }
    assert!(stereo_bm(l.view(), r.view(), &ok).is_ok());
}

#[test]
fn simd_row_pass_equals_portable() {
    // Odd sizes, both shorts-path disparity counts the AVX-512 pass takes (32, 64) and one it leaves (48),
    // uniqueness on and off, texture threshold, min_disparity < 0 and > 0, and the left–right check (cost map).
    // Synthetic noise (every pixel textured and unique) and the real motorcycle crops of the goldens (textureless
    // and ambiguous areas, so the texture and uniqueness outcomes vary).
    for (w, h) in [(87, 19), (130, 33), (203, 71)] {
        let (l, r) = pair(w, h, 9);
        simd_equals_portable_on(&l, &r);
    }
    for tag in ["97x61", "251x187"] {
        let load = |side: &str| {
            let path = format!("{}/../fixtures/inputs/stereo_{side}_{tag}.png", env!("CARGO_MANIFEST_DIR"));
            peregrine_kernels::io::load_gray_u8(&path).unwrap()
        };
        simd_equals_portable_on(&load("left"), &load("right"));
    }
}

fn simd_equals_portable_on(l: &Image<u8>, r: &Image<u8>) {
    let (w, h) = l.size();
    for p in [
        StereoBmParams { num_disparities: 64, block_size: 15, ..Default::default() },
        StereoBmParams {
            num_disparities: 64,
            block_size: 5,
            uniqueness_ratio: 0,
            texture_threshold: 0,
            ..Default::default()
        },
        StereoBmParams {
            num_disparities: 32,
            block_size: 21,
            min_disparity: -5,
            disp12_max_diff: 1,
            ..Default::default()
        },
        StereoBmParams {
            num_disparities: 32,
            block_size: 9,
            min_disparity: 3,
            uniqueness_ratio: 40,
            ..Default::default()
        },
        StereoBmParams {
            num_disparities: 64,
            block_size: 11,
            pre_filter_type: PreFilterType::NormalizedResponse,
            pre_filter_cap: 31,
            texture_threshold: 300,
            ..Default::default()
        },
        StereoBmParams { num_disparities: 48, block_size: 7, ..Default::default() },
    ] {
        if p.block_size as usize >= h || (p.num_disparities + p.block_size) as usize >= w {
            continue;
        }
        for bands in [1, 4] {
            let fast = compute_impl(l.view(), r.view(), &p, bands, true).unwrap();
            let portable = compute_impl(l.view(), r.view(), &p, bands, false).unwrap();
            assert_eq!(fast, portable, "{w}×{h} {p:?} bands {bands}");
        }
    }
}
