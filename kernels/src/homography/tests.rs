use super::*;
use crate::test_util::noise;

fn truth() -> [[f64; 3]; 3] {
    [[0.93, 0.11, 12.5], [-0.07, 1.04, -8.25], [1.5e-4, -2.2e-4, 1.0]]
}

fn apply(h: &[[f64; 3]; 3], p: Vec2) -> Vec2 {
    let (x, y) = (f64::from(p.x), f64::from(p.y));
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    Vec2::new(((h[0][0] * x + h[0][1] * y + h[0][2]) / w) as f32, ((h[1][0] * x + h[1][1] * y + h[1][2]) / w) as f32)
}

/// `n` points spread over 400×300 and their images under `truth()`, with ±`jitter` px of seeded noise on dst.
fn pairs(n: usize, jitter: f32, seed: u64) -> (Vec<Vec2>, Vec<Vec2>) {
    let r = noise(4 * n, seed);
    let src: Vec<Vec2> = (0..n)
        .map(|i| Vec2::new(f32::from(r[4 * i]) * 1.6 + f32::from(r[4 * i + 1]) / 160.0, f32::from(r[4 * i + 2]) * 1.2))
        .collect();
    let dst = src
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let j = (f32::from(r[4 * i + 3]) / 255.0 - 0.5) * 2.0 * jitter;
            apply(&truth(), p) + Vec2::new(j, -0.7 * j)
        })
        .collect();
    (src, dst)
}

fn max_rel(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    let m = b.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter().flatten().zip(b.iter().flatten()).fold(0.0f64, |w, (x, y)| w.max((x - y).abs())) / m
}

#[test]
fn exact_correspondences_recover_the_matrix() {
    let (s, d) = pairs(40, 0.0, 1);
    let h = find_homography(&s, &d, HomographyMethod::AllPoints).unwrap();
    // dst is rounded to f32 (≈ 3e-5 px at 300 px), so the fit is exact to ~1e-6 of the translation.
    assert!(max_rel(&h.h, &truth()) < 2e-6, "{:?}", h.h);
    assert!(h.inliers.iter().all(|&b| b));
    // Four points: the exact solution.
    let h4 = find_homography(&s[..4], &d[..4], HomographyMethod::AllPoints).unwrap();
    assert!(max_rel(&h4.h, &truth()) < 1e-4, "{:?}", h4.h);
}

#[test]
fn refinement_lowers_the_reprojection_error_of_the_linear_estimate() {
    let (s, d) = pairs(60, 1.0, 2);
    let lin = dlt::dlt(&s, &d).unwrap();
    let refined = dlt::refine(&s, &d, &lin).unwrap();
    let cost = |h: &dlt::Mat3| s.iter().zip(&d).map(|(&a, &b)| f64::from(dlt::reproj_err2(h, a, b))).sum::<f64>();
    assert!(cost(&refined) < cost(&lin), "{} vs {}", cost(&refined), cost(&lin));
}

#[test]
fn ransac_separates_outliers_and_is_deterministic() {
    let (s, mut d) = pairs(200, 0.5, 3);
    // 30% gross outliers.
    let r = noise(400, 9);
    for i in (0..200).filter(|i| i % 10 < 3) {
        d[i] += Vec2::new(f32::from(r[2 * i]) - 128.0, f32::from(r[2 * i + 1]) - 128.0) * 0.5 + Vec2::new(20.0, 20.0);
    }
    let p = RansacParams::default();
    let h = find_homography(&s, &d, HomographyMethod::Ransac(p)).unwrap();
    for (i, &inl) in h.inliers.iter().enumerate() {
        assert_eq!(inl, i % 10 >= 3, "point {i}");
    }
    // ±0.5 px noise on 140 inliers: the fitted map stays within 0.3 px of the true one over the inliers' area.
    let worst = s.iter().map(|&p| (apply(&h.h, p) - apply(&truth(), p)).length()).fold(0.0f32, f32::max);
    assert!(worst < 0.3, "worst {worst} px: {:?}", h.h);
    let again = find_homography(&s, &d, HomographyMethod::Ransac(p)).unwrap();
    assert_eq!(h, again);
}

#[test]
fn bad_input_is_an_error() {
    let (s, d) = pairs(10, 0.0, 4);
    let m = HomographyMethod::AllPoints;
    // Mismatched lengths, fewer than 4 correspondences.
    assert!(find_homography(&s, &d[..9], m).is_err());
    let e = find_homography(&s[..3], &d[..3], m).unwrap_err();
    assert!(e.to_string().contains("at least 4"), "{e}");
    // Non-finite.
    let mut bad = s.clone();
    bad[5].y = f32::NAN;
    let e = find_homography(&bad, &d, m).unwrap_err();
    assert!(e.to_string().contains("src point 5"), "{e}");
    let mut inf = d.clone();
    inf[0].x = f32::INFINITY;
    assert!(find_homography(&s, &inf, HomographyMethod::Ransac(RansacParams::default())).is_err());
    // Collinear points, and all points equal.
    let line: Vec<Vec2> = (0..10).map(|i| Vec2::new(i as f32, 2.0 * i as f32 + 1.0)).collect();
    let e = find_homography(&line, &d, m).unwrap_err();
    assert!(e.to_string().contains("degenerate"), "{e}");
    assert!(find_homography(&s, &line, HomographyMethod::Ransac(RansacParams::default())).is_err());
    let same = vec![Vec2::new(3.0, 4.0); 10];
    assert!(find_homography(&same, &d, m).is_err());
    // Bad RANSAC parameters.
    for p in [
        RansacParams { reproj_threshold: 0.0, ..Default::default() },
        RansacParams { reproj_threshold: f64::NAN, ..Default::default() },
        RansacParams { confidence: 1.5, ..Default::default() },
        RansacParams { max_iters: 0, ..Default::default() },
    ] {
        assert!(find_homography(&s, &d, HomographyMethod::Ransac(p)).is_err(), "{p:?}");
    }
}

#[test]
fn sample_check_rejects_collinear_and_folded_samples() {
    let sq = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
    assert!(check_subset(&sq, &sq));
    let mirrored = sq.map(|p| Vec2::new(-p.x, p.y));
    assert!(check_subset(&sq, &mirrored));
    let folded = [sq[0], sq[1], sq[3], sq[2]];
    assert!(!check_subset(&sq, &folded));
    let col = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(2.0, 2.0), Vec2::new(0.0, 1.0)];
    assert!(!check_subset(&col, &sq));
}

#[test]
fn iteration_count_follows_the_confidence_formula() {
    assert_eq!(update_num_iters(0.995, 0.0, 2000), 0);
    // 50% outliers: log(0.005)/log(1 − 0.0625) = 82.1 → 82.
    assert_eq!(update_num_iters(0.995, 0.5, 2000), 82);
    assert_eq!(update_num_iters(0.995, 0.99, 2000), 2000);
}
