//! The end-to-end test: an object cropped from one real photograph, pasted into another through a known
//! homography; SIFT + ratio test + RANSAC must recover the object's corners within 1 px.

use super::*;
use crate::ImageView;
use crate::image::Image;
use crate::io::load_gray_u8;
use crate::matching::{BfMatcher, ratio_test};
use crate::sift::{DESCRIPTOR_SIZE, Sift, SiftParams};

fn fixture(name: &str) -> Image<u8> {
    let path = format!("{}/../fixtures/inputs/{name}", env!("CARGO_MANIFEST_DIR"));
    load_gray_u8(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn map(h: &[[f64; 3]; 3], x: f64, y: f64) -> (f64, f64) {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    ((h[0][0] * x + h[0][1] * y + h[0][2]) / w, (h[1][0] * x + h[1][1] * y + h[1][2]) / w)
}

/// 3×3 inverse (adjugate / determinant).
fn inverse(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 2, 1, 2), -c(0, 2, 1, 2), c(0, 1, 1, 2)],
        [-c(1, 2, 0, 2), c(0, 2, 0, 2), -c(0, 1, 0, 2)],
        [c(1, 2, 0, 1), -c(0, 2, 0, 1), c(0, 1, 0, 1)],
    ];
    let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
    adj.map(|r| r.map(|v| v / det))
}

#[test]
fn sift_ratio_ransac_recovers_a_pasted_object() {
    // The object: a 200×200 crop of the camera photograph (the cameraman's head and camera).
    let camera = fixture("camera_512.png");
    let obj = camera.view().crop(150, 40, 200, 200).unwrap().to_image();
    // The scene: the motorcycle photograph; the object pasted with a perspective warp (bilinear, inverse map).
    let mut scene = fixture("bench.png");
    let truth = [[0.82, 0.21, 310.0], [-0.12, 0.9, 120.0], [2.4e-4, 3.1e-4, 1.0]];
    let inv = inverse(&truth);
    for y in 0..scene.height() {
        for x in 0..scene.width() {
            let (u, v) = map(&inv, x as f64, y as f64);
            if u < 0.0 || v < 0.0 || u > 199.0 || v > 199.0 {
                continue;
            }
            let (u0, v0) = (u.floor() as usize, v.floor() as usize);
            let (u1, v1) = ((u0 + 1).min(199), (v0 + 1).min(199));
            let (fu, fv) = (u - u0 as f64, v - v0 as f64);
            let p = |a: usize, b: usize| f64::from(obj.get(a, b).unwrap_or(0));
            let val =
                (p(u0, v0) * (1.0 - fu) + p(u1, v0) * fu) * (1.0 - fv) + (p(u0, v1) * (1.0 - fu) + p(u1, v1) * fu) * fv;
            scene.row_mut(y)[x] = val.round().clamp(0.0, 255.0) as u8;
        }
    }
    let sift = Sift::new(SiftParams::default()).unwrap();
    let (ko, dobj) = sift.detect_and_compute(obj.view(), None).unwrap();
    let (ks, dscene) = sift.detect_and_compute(scene.view(), None).unwrap();
    let qv = ImageView::from_slice(&dobj.data, DESCRIPTOR_SIZE, dobj.rows()).unwrap();
    let tv = ImageView::from_slice(&dscene.data, DESCRIPTOR_SIZE, dscene.rows()).unwrap();
    let knn = BfMatcher::default().knn_match(qv, tv, 2).unwrap();
    let good = ratio_test(&knn, 0.75).unwrap();
    assert!(good.len() >= 20, "{} ratio-test matches", good.len());
    let src: Vec<Vec2> = good.iter().map(|m| Vec2::new(ko[m.query].x, ko[m.query].y)).collect();
    let dst: Vec<Vec2> = good.iter().map(|m| Vec2::new(ks[m.train].x, ks[m.train].y)).collect();
    let fit = find_homography(&src, &dst, HomographyMethod::Ransac(RansacParams::default())).unwrap();
    let inliers = fit.inliers.iter().filter(|&&b| b).count();
    let mut worst = 0.0f64;
    for (x, y) in [(0.0, 0.0), (199.0, 0.0), (199.0, 199.0), (0.0, 199.0)] {
        let (a, b) = (map(&fit.h, x, y), map(&truth, x, y));
        worst = worst.max(((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt());
    }
    assert!(worst < 1.0, "corners off by {worst:.3} px ({inliers} inliers of {} matches)", good.len());
    eprintln!("pasted object: {} matches, {inliers} inliers, worst corner error {worst:.3} px", good.len());
}
