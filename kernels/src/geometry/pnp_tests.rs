//! Unit tests of solve_pnp / solve_pnp_ransac: exact recovery, the extrinsic guess, determinism, and every
//! bad-input class of issue 5 (too few points, collinear / coincident points, non-finite values, mismatched
//! lengths, a singular camera).

use glam::{DVec2, DVec3};

use super::*;
use crate::Error;

fn cam() -> Camera {
    Camera { fx: 600.0, fy: 590.0, cx: 320.0, cy: 240.0 }
}

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn problem(n: usize, planar: bool, seed: u64, dist: &Distortion) -> (Vec<DVec3>, Vec<DVec2>, Pose) {
    let mut u = lcg(seed);
    let obj: Vec<DVec3> = (0..n).map(|_| DVec3::new(u(), u(), if planar { 0.0 } else { u() })).collect();
    let pose = Pose { rvec: [0.3, -0.2, 0.4], tvec: [0.2, -0.1, 5.0] };
    let img = project_points(&obj, pose.rvec, pose.tvec, &cam(), dist).unwrap();
    (obj, img, pose)
}

fn close(a: &Pose, b: &Pose, tol: f64) -> bool {
    a.rvec.iter().zip(&b.rvec).chain(a.tvec.iter().zip(&b.tvec)).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn recovers_exact_poses() {
    let d = Distortion::from_slice(&[-0.2, 0.05, 0.001, -0.001, 0.01]).unwrap();
    for (n, planar) in [(6, false), (50, false), (4, true), (50, true)] {
        let (obj, img, truth) = problem(n, planar, 7 + n as u64, &d);
        let s = solve_pnp(&obj, &img, &cam(), &d, &PnpParams::default()).unwrap();
        assert_eq!(s.init, if planar { PnpInit::Homography } else { PnpInit::Dlt });
        assert!(close(&s.pose, &truth, 1e-9), "n={n} planar={planar}: {:?}", s.pose);
        assert!(s.rms < 1e-9);
    }
}

#[test]
fn extrinsic_guess_is_used() {
    let (obj, img, truth) = problem(5, false, 3, &Distortion::none());
    let guess = Pose { rvec: [0.32, -0.18, 0.41], tvec: [0.25, -0.05, 5.3] };
    let p = PnpParams { extrinsic_guess: Some(guess), ..Default::default() };
    let s = solve_pnp(&obj, &img, &cam(), &Distortion::none(), &p).unwrap();
    assert_eq!(s.init, PnpInit::Guess);
    assert!(close(&s.pose, &truth, 1e-9));
}

#[test]
fn ransac_is_deterministic_and_finds_outliers() {
    let (obj, mut img, truth) = problem(60, false, 11, &Distortion::none());
    for i in (0..60).step_by(4) {
        img[i].x += 50.0 + i as f64;
    }
    let p = RansacParams { seed: 42, ..Default::default() };
    let a = solve_pnp_ransac(&obj, &img, &cam(), &Distortion::none(), &p).unwrap();
    let b = solve_pnp_ransac(&obj, &img, &cam(), &Distortion::none(), &p).unwrap();
    assert_eq!(a, b);
    let want: Vec<usize> = (0..60).filter(|i| i % 4 != 0).collect();
    assert_eq!(a.inliers, want);
    assert!(close(&a.solution.pose, &truth, 1e-9));
}

fn refuses<T: std::fmt::Debug>(r: crate::Result<T>, needle: &str) {
    let e = r.expect_err("must be an error");
    assert!(e.to_string().contains(needle), "{e}");
}

#[test]
fn bad_input_is_an_error() {
    let none = Distortion::none();
    let dp = PnpParams::default();
    // Too few points: 3 (any), 5 non-planar (the DLT needs 6).
    let (obj, img, _) = problem(3, true, 1, &none);
    refuses(solve_pnp(&obj, &img, &cam(), &none, &dp), "at least 4");
    let (obj, img, _) = problem(5, false, 1, &none);
    refuses(solve_pnp(&obj, &img, &cam(), &none, &dp), "at least 6");
    refuses(solve_pnp_ransac(&obj[..4], &img[..4], &cam(), &none, &RansacParams::default()), "at least 5");
    // Mismatched lengths.
    let (obj, img, _) = problem(10, false, 2, &none);
    assert!(matches!(solve_pnp(&obj, &img[..9], &cam(), &none, &dp), Err(Error::SizeMismatch { .. })));
    // Non-finite values.
    let mut bad = obj.clone();
    bad[3].y = f64::NAN;
    assert!(matches!(solve_pnp(&bad, &img, &cam(), &none, &dp), Err(Error::NonFinite { .. })));
    let mut badi = img.clone();
    badi[1].x = f64::INFINITY;
    assert!(matches!(solve_pnp(&obj, &badi, &cam(), &none, &dp), Err(Error::NonFinite { .. })));
    // Singular camera.
    refuses(solve_pnp(&obj, &img, &Camera { fx: 0.0, ..cam() }, &none, &dp), "singular");
    // Coincident and collinear object points.
    let same = vec![DVec3::new(0.1, 0.2, 0.3); 8];
    refuses(solve_pnp(&same, &img[..8], &cam(), &none, &dp), "coincident");
    let line: Vec<DVec3> = (0..8).map(|i| DVec3::new(i as f64, 2.0 * i as f64, 1.0)).collect();
    refuses(solve_pnp(&line, &img[..8], &cam(), &none, &dp), "collinear");
    // Coincident image points.
    let one = vec![DVec2::new(100.0, 100.0); 10];
    refuses(solve_pnp(&obj, &one, &cam(), &none, &dp), "image points");
    // Bad RANSAC parameters.
    let r = RansacParams { reprojection_error: -1.0, ..Default::default() };
    refuses(solve_pnp_ransac(&obj, &img, &cam(), &none, &r), "reprojection_error");
    let r = RansacParams { confidence: 1.0, ..Default::default() };
    refuses(solve_pnp_ransac(&obj, &img, &cam(), &none, &r), "confidence");
}

#[test]
fn pinhole_path_gives_the_general_paths_bits() {
    // The no-distortion loop must compute exactly what the distortion loop computes at k = 0.
    let d = Distortion::none();
    for (n, planar) in [(7, false), (40, true)] {
        let (obj, img, truth) = problem(n, planar, 21 + n as u64, &d);
        let img: Vec<DVec2> =
            img.iter().enumerate().map(|(i, p)| *p + DVec2::new(0.3 * (i % 3) as f64, -0.2)).collect();
        let x = [truth.rvec[0] + 0.01, truth.rvec[1], truth.rvec[2] - 0.02, truth.tvec[0], truth.tvec[1] + 0.1, 5.2];
        let (mut a0, mut g0, mut a1, mut g1) = ([[0.0; 6]; 6], [0.0; 6], [[0.0; 6]; 6], [0.0; 6]);
        let c0 = super::pnp::accumulate::<true>(&obj, &img, &cam(), &d, &x, Some((&mut a0, &mut g0)));
        let c1 = super::pnp::accumulate::<false>(&obj, &img, &cam(), &d, &x, Some((&mut a1, &mut g1)));
        assert_eq!(c0.to_bits(), c1.to_bits());
        assert_eq!(a0.map(|r| r.map(f64::to_bits)), a1.map(|r| r.map(f64::to_bits)));
        assert_eq!(g0.map(f64::to_bits), g1.map(f64::to_bits));
        let c2 = super::pnp::accumulate::<false>(&obj, &img, &cam(), &d, &x, None);
        assert_eq!(c0.to_bits(), c2.to_bits());
        assert!(c0 > 0.0);
    }
}
