//! Real-data check of `solve_pnp`: a planar target made from a real photograph (scikit-image `camera`, printed as
//! a 0.30 m square inside a white frame) rendered by `fixtures/cases_pnp.py` through a known pose and a realistic
//! barrel-distortion lens (640×480, k1 = −0.24). This test finds the frame's four outer corners in the rendered
//! image (good_features_to_track, the extreme corners, corner_sub_pix) and recovers the pose from them.
//!
//! Tolerance: the corners are found to a few tenths of a pixel on a bilinearly resampled edge; with four points of a
//! 0.33 m target at 0.62 m that bounds the pose to about 0.5° and 1 % of the distance (measured figures printed).

use std::path::Path;

use glam::{DVec2, DVec3, Vec2};
use peregrine::kernels::TermCriteria;
use peregrine::kernels::features::{GfttParams, SubPixParams, corner_sub_pix, good_features_to_track};
use peregrine::kernels::geometry::{Camera, Distortion, PnpParams, project_points, rodrigues, solve_pnp};
use peregrine::kernels::io;
use serde_json::Value;

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("truth: {k} is not a number"))
}
fn list(v: &Value) -> Vec<f64> {
    v.as_array().expect("truth: not a list").iter().map(|x| x.as_f64().expect("truth: non-number")).collect()
}

#[test]
fn pose_of_a_rendered_photograph_target() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/inputs");
    let img = io::load_gray_u8(dir.join("pnp_target_render.png")).expect("rendered target");
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("pnp_target_truth.json")).expect("truth")).unwrap();
    let c = &truth["camera"];
    let cam = Camera { fx: num(c, "fx"), fy: num(c, "fy"), cx: num(c, "cx"), cy: num(c, "cy") };
    let dist = Distortion::from_slice(&list(&truth["dist"])).unwrap();
    let (rt, tt) = (list(&truth["rvec"]), list(&truth["tvec"]));

    let params = GfttParams { max_corners: 400, quality_level: 0.01, min_distance: 8.0, ..GfttParams::default() };
    let corners = good_features_to_track(img.view(), None, &params).unwrap();
    assert!(corners.len() >= 4);
    // The frame's outer corners are the extremes of x + y and x − y: TL, TR, BR, BL (the object's order).
    let pick = |f: &dyn Fn(f32, f32) -> f32| {
        let c = corners.iter().max_by(|a, b| f(a.x, a.y).total_cmp(&f(b.x, b.y))).unwrap();
        Vec2::new(c.x, c.y)
    };
    let mut pts = vec![pick(&|x, y| -x - y), pick(&|x, y| x - y), pick(&|x, y| x + y), pick(&|x, y| y - x)];
    let sp = SubPixParams { win_size: (5, 5), zero_zone: (-1, -1), criteria: TermCriteria::new(40, 0.001) };
    corner_sub_pix(img.view(), &mut pts, &sp).unwrap();
    let image: Vec<DVec2> = pts.iter().map(|p| DVec2::new(f64::from(p.x), f64::from(p.y))).collect();
    let object: Vec<DVec3> = truth["corners_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = list(p);
            DVec3::new(p[0], p[1], p[2])
        })
        .collect();

    // The corners found lie near the true corners' projections.
    let want = project_points(&object, [rt[0], rt[1], rt[2]], [tt[0], tt[1], tt[2]], &cam, &dist).unwrap();
    let corner_err = image.iter().zip(&want).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
    println!("corner localisation: max {corner_err:.3} px");
    assert!(corner_err < 1.0, "corners {image:?}, true projections {want:?}");

    let s = solve_pnp(&object, &image, &cam, &dist, &PnpParams::default()).unwrap();
    let (ra, rb) = (rodrigues(s.pose.rvec).unwrap().matrix, rodrigues([rt[0], rt[1], rt[2]]).unwrap().matrix);
    let tr: f64 = (0..3).map(|i| (0..3).map(|k| ra[i][k] * rb[i][k]).sum::<f64>()).sum();
    let rot_deg = ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    let dt = (0..3).map(|i| (s.pose.tvec[i] - tt[i]).powi(2)).sum::<f64>().sqrt();
    let t_rel = dt / tt.iter().map(|v| v * v).sum::<f64>().sqrt();
    println!("recovered pose: rotation error {rot_deg:.4}°, translation error {t_rel:.2e} rel, rms {:.3} px", s.rms);
    assert!(rot_deg < 0.5 && t_rel < 1e-2, "pose {:?} vs truth r {rt:?} t {tt:?}", s.pose);
}
