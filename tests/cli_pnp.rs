//! End-to-end tests of `peregrine pnp`: the JSON shape, plain and RANSAC, the --dist override, and the error policy
//! (one `error: …` line, exit 1 for refused input, 2 for usage). The pose values themselves are checked against
//! OpenCV by the golden tests; here only what the CLI decides (keys, inlier lists, that data reach the library).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_peregrine");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("peregrine-cli-pnp-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn write_npy(path: &Path, rows: &[Vec<f64>]) {
    let cols = rows[0].len() as u64;
    let data: Vec<f64> = rows.iter().flatten().copied().collect();
    peregrine::kernels::io::write_npy_array(path, &[rows.len() as u64, cols], &data).unwrap();
}

/// A 3-D grid seen by a 640×480 camera at a known pose, pixels projected by the library.
fn setup(outlier: bool) -> (PathBuf, PathBuf, PathBuf) {
    use peregrine::kernels::geometry::{Camera, Distortion, project_points};
    let cam = Camera { fx: 600.0, fy: 600.0, cx: 320.0, cy: 240.0 };
    let obj: Vec<glam::DVec3> = (0..27)
        .map(|i| glam::DVec3::new((i % 3) as f64 * 0.5, ((i / 3) % 3) as f64 * 0.5, (i / 9) as f64 * 0.5))
        .collect();
    let mut img = project_points(&obj, [0.1, 0.2, -0.1], [-0.5, -0.4, 5.0], &cam, &Distortion::none()).unwrap();
    if outlier {
        img[4].x += 80.0;
    }
    let tag = if outlier { "o" } else { "c" };
    let (o, i, c) = (tmp(&format!("obj_{tag}.npy")), tmp(&format!("img_{tag}.npy")), tmp("cam.json"));
    write_npy(&o, &obj.iter().map(|p| vec![p.x, p.y, p.z]).collect::<Vec<_>>());
    write_npy(&i, &img.iter().map(|p| vec![p.x, p.y]).collect::<Vec<_>>());
    std::fs::write(&c, r#"{"fx": 600, "fy": 600, "cx": 320, "cy": 240}"#).unwrap();
    (o, i, c)
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(BIN).args(args).output().expect("run peregrine");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn pnp_prints_the_pose() {
    let (o, i, c) = setup(false);
    let (code, out, err) = run(&["pnp", "--object", s(&o), "--image", s(&i), "--camera", s(&c)]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let t: Vec<f64> = v["tvec"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!((t[2] - 5.0).abs() < 1e-9, "{v}");
    assert_eq!(v["rvec"].as_array().unwrap().len(), 3);
    assert!(v["rms"].as_f64().unwrap() < 1e-9);
    assert_eq!(v["inliers"].as_array().unwrap().len(), 27);
}

#[test]
fn pnp_ransac_drops_the_outlier() {
    let (o, i, c) = setup(true);
    let (code, out, err) =
        run(&["pnp", "--object", s(&o), "--image", s(&i), "--camera", s(&c), "--ransac", "--reprojection-error", "4"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let inl: Vec<u64> = v["inliers"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    assert_eq!(inl.len(), 26);
    assert!(!inl.contains(&4));
}

#[test]
fn pnp_errors() {
    let (o, i, c) = setup(false);
    // --dist with 3 values is refused by the library (exit 1, one line).
    let (code, _, err) = run(&["pnp", "--object", s(&o), "--image", s(&i), "--camera", s(&c), "--dist", "0.1,0,0"]);
    assert_eq!(code, 1);
    assert_eq!(err.lines().count(), 1);
    assert!(err.starts_with("error: "), "{err}");
    // Swapped files: the shapes are wrong.
    let (code, _, err) = run(&["pnp", "--object", s(&i), "--image", s(&o), "--camera", s(&c)]);
    assert_eq!(code, 1, "{err}");
    // A singular camera.
    let bad = tmp("cam_bad.json");
    std::fs::write(&bad, r#"{"fx": 0, "fy": 600, "cx": 320, "cy": 240}"#).unwrap();
    let (code, _, err) = run(&["pnp", "--object", s(&o), "--image", s(&i), "--camera", s(&bad)]);
    assert_eq!(code, 1);
    assert!(err.contains("singular"), "{err}");
    // Missing required flag: usage error.
    let (code, _, _) = run(&["pnp", "--object", s(&o)]);
    assert_eq!(code, 2);
}
