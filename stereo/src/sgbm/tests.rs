//! Unit tests: vector kernels against scalar references, parameter and input errors.

use peregrine_kernels::Image;

use super::cost::{RowCost, pixel_cost_scalar};
use super::median::{median3, median3_scalar};
use super::*;
use super::{cost, sgbm5, three_way};

fn pair(w: usize, h: usize, shift: usize) -> (Image<u8>, Image<u8>) {
    let f = |x: usize, y: usize| (((x * 37) ^ (y * 91)).wrapping_mul(2654435761) >> 7) as u8;
    (Image::from_fn(w, h, f), Image::from_fn(w, h, |x, y| f(x + shift, y)))
}

#[test]
fn pixel_cost_matches_scalar() {
    // nd 16 and 48 exercise the u8 loop's 16-lane tail, 32 and 64 its whole 32-lane groups.
    for (min_d, w, nd) in
        [(0, 53, 32), (-7, 40, 32), (5, 61, 32), (-40, 50, 32), (0, 40, 16), (-3, 70, 48), (2, 90, 64)]
    {
        let p = StereoSgbm { min_disparity: min_d, num_disparities: nd, block_size: 3, ..Default::default() };
        let (l, r) = pair(w, 5, 3);
        let g = p.geometry(w, 5).unwrap();
        let mut rc = RowCost::new(&g);
        let mut hs = vec![0i16; g.width1 * g.nd];
        for y in 0..5 {
            rc.hsum_row(&g, l.view(), r.view(), y, &mut hs);
            for x in 0..g.width1 {
                for d in 0..g.nd {
                    let mut want = 0i32;
                    for j in -(g.sw2 as i64)..=g.sw2 as i64 {
                        let xx = (x as i64 + j).clamp(0, g.width1 as i64 - 1) as usize;
                        want += pixel_cost_scalar(&g, l.view(), r.view(), y, xx + g.min_x1, d) as i32;
                    }
                    assert_eq!(hs[x * g.nd + d] as i32, want, "min_d {min_d} y {y} x {x} d {d}");
                }
            }
        }
    }
}

#[test]
fn median_matches_scalar() {
    for (w, h) in [(1, 1), (1, 7), (7, 1), (16, 3), (35, 9), (50, 2)] {
        let img = Image::from_fn(w, h, |x, y| ((x * 7919 + y * 104729) % 613) as i16 - 300);
        assert_eq!(median3(&img).as_slice(), median3_scalar(&img).as_slice(), "{w}x{h}");
    }
}

#[test]
fn bad_input_is_an_error() {
    let (l, r) = pair(64, 20, 4);
    let ok = StereoSgbm::default();
    assert!(ok.compute(l.view(), r.view()).is_ok());
    let (l2, _) = pair(63, 20, 4);
    assert!(ok.compute(l2.view(), r.view()).is_err(), "size mismatch");
    let empty = Image::<u8>::new(0, 0);
    assert!(ok.compute(empty.view(), empty.view()).is_err(), "empty");
    for nd in [0, -16, 8, 24] {
        let p = StereoSgbm { num_disparities: nd, ..ok };
        assert!(p.compute(l.view(), r.view()).is_err(), "num_disparities {nd}");
    }
    for bs in [2, 4, 129] {
        let p = StereoSgbm { block_size: bs, ..ok };
        assert!(p.compute(l.view(), r.view()).is_err(), "block_size {bs}");
    }
    for cap in [-1, 64] {
        let p = StereoSgbm { pre_filter_cap: cap, ..ok };
        assert!(p.compute(l.view(), r.view()).is_err(), "pre_filter_cap {cap}");
    }
    assert!(StereoSgbm { uniqueness_ratio: 100, ..ok }.compute(l.view(), r.view()).is_err());
    assert!(StereoSgbm { p2: 40000, ..ok }.compute(l.view(), r.view()).is_err());
    assert!(StereoSgbm { min_disparity: -3000, ..ok }.compute(l.view(), r.view()).is_err());
    // Too narrow: 64 columns, 64 disparities, block 3.
    let p = StereoSgbm { num_disparities: 64, ..ok };
    assert!(p.compute(l.view(), r.view()).is_err(), "narrow");
    let p = StereoSgbm { num_disparities: 48, block_size: 17, ..ok };
    assert!(p.compute(l.view(), r.view()).is_err(), "narrow with block");
    for mode in [SgbmMode::Sgbm, SgbmMode::ThreeWay] {
        let p = StereoSgbm { num_disparities: 48, block_size: 5, mode, ..ok };
        assert!(p.compute(l.view(), r.view()).is_ok(), "{mode:?} fits");
    }
}

#[test]
fn shifted_copy_gives_the_shift() {
    let (l, r) = pair(96, 40, 6);
    for mode in [SgbmMode::Sgbm, SgbmMode::ThreeWay] {
        let p = StereoSgbm { num_disparities: 16, block_size: 5, mode, ..Default::default() };
        let d = p.compute(l.view(), r.view()).unwrap();
        let v = d.row(20)[50];
        assert_eq!(v, 6 * 16, "{mode:?}");
    }
}

/// Small-range pseudo-random lanes, so that ties (the case the argmin rules are about) are frequent.
fn lanes(seed: &mut u64, range: i16, base: i16) -> [i16; cost::LANES] {
    std::array::from_fn(|_| {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        base + ((*seed >> 33) % range as u64) as i16
    })
}

#[test]
fn lane_shifts_match_scalar() {
    use wide::i16x16;
    let mut seed = 7u64;
    for _ in 0..200 {
        let (a, b) = (lanes(&mut seed, 30000, -15000), lanes(&mut seed, 30000, -15000));
        let dn: [i16; 16] = cost::down1(i16x16::from(a), i16x16::from(b)).into();
        let up: [i16; 16] = cost::up1(i16x16::from(a), i16x16::from(b)).into();
        let sw: [i16; 16] = cost::swap_halves(i16x16::from(a)).into();
        for l in 0..16 {
            assert_eq!(dn[l], if l == 0 { a[15] } else { b[l - 1] });
            assert_eq!(up[l], if l < 15 { a[l + 1] } else { b[0] });
            assert_eq!(sw[l], a[l ^ 8]);
        }
    }
}

#[test]
fn vector_argmins_match_scalar() {
    let mut seed = 11u64;
    for i in 0..5000 {
        let range = [2, 3, 5, 40][i % 4];
        let mn = lanes(&mut seed, range, i16::MAX - range + 1 - (i % 2) as i16 * 100);
        let ps: [i16; 16] = std::array::from_fn(|l| lanes(&mut seed, 4, 0)[l] * 16 - (i % 3 == 0) as i16);
        assert_eq!(
            three_way::eight_lane_argmin_v(mn, ps),
            three_way::eight_lane_argmin_scalar(mn, ps),
            "{mn:?} {ps:?}"
        );
        let (a, b) = (wide::i16x16::from(mn), wide::i16x16::from(ps));
        assert_eq!(sgbm5::first_min(a, b), sgbm5::first_min_scalar(mn, ps), "{mn:?} {ps:?}");
    }
}

#[test]
fn three_way_is_independent_of_thread_count() {
    let (l, r) = pair(120, 37, 5);
    let p = StereoSgbm { num_disparities: 32, block_size: 5, mode: SgbmMode::ThreeWay, ..Default::default() };
    let run = |t: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        pool.install(|| p.compute(l.view(), r.view()).unwrap())
    };
    let one = run(1);
    for t in [2, 3, 4] {
        assert_eq!(run(t).as_slice(), one.as_slice(), "{t} threads");
    }
}
