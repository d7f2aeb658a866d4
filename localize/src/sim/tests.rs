//! Tests of the simulator as a whole: geometry against a closed form, noise statistics, determinism, files.

use super::*;
use crate::error::Error;
use std::path::Path;

fn wall_scene() -> Scene {
    Scene {
        name: "wall".into(),
        room: None,
        objects: vec![Object::Plane { point: [3.0, 0.0, 0.0], normal: [-1.0, 0.0, 0.0], albedo: 0.8 }],
    }
}

fn clean_camera() -> TofCamera {
    TofCamera {
        noise: NoiseModel { sigma: 0.0, ..Default::default() },
        flying_prob: 0.0,
        dropout_prob: 0.0,
        min_amplitude: 0.0,
        ..Default::default()
    }
}

#[test]
fn a_wall_ahead_has_constant_depth_and_pinhole_x() {
    let cam = clean_camera();
    let m = Mounting { height: 0.9, forward: 0.1, tilt_deg: 0.0 };
    let f = cam.render(&wall_scene(), &m, Pose2::default(), 1, 0).unwrap();
    let (fx, fy, cx, cy) = cam.intrinsics();
    // SR4000: fx = 88 / tan(21.8°) = 220.0, fy = 72 / tan(17.3°) = 231.1.
    assert!((fx - 220.0).abs() < 0.1 && (fy - 231.1).abs() < 0.1, "{fx} {fy}");
    for v in [0, 71, 143] {
        for u in [0, 88, 175] {
            let i = (v * 176 + u) * 3;
            // Tolerance: f32 storage of values near 3 m (ulp 2.4e-7) after f64 ray casting.
            assert!((f.xyz[i + 2] - 2.9).abs() < 1e-5, "z {}", f.xyz[i + 2]);
            assert!((f64::from(f.xyz[i]) - (u as f64 - cx) / fx * 2.9).abs() < 1e-5);
            assert!((f64::from(f.xyz[i + 1]) + (v as f64 - cy) / fy * 2.9).abs() < 1e-5, "y is up");
        }
    }
}

#[test]
fn range_noise_has_the_configured_sigma_and_is_seeded() {
    let mut cam = clean_camera();
    cam.noise.sigma = 0.01;
    let m = Mounting { tilt_deg: 0.0, ..Default::default() };
    let f = cam.render(&wall_scene(), &m, Pose2::default(), 5, 3).unwrap();
    // Central 40 × 40 pixels: range noise projects on z by cos(angle) ≥ 0.98 there.
    let mut z = Vec::new();
    for v in 52..92 {
        for u in 68..108 {
            z.push(f64::from(f.xyz[(v * 176 + u) * 3 + 2]) - 2.9);
        }
    }
    let n = z.len() as f64;
    let sd = (z.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    // Tolerance: sample sd of 1600 values has relative standard error 1.8 %; the cos factor 0.98..1 adds 2 %.
    assert!((sd - 0.01).abs() < 0.001, "sd {sd}");
    assert_eq!(f, cam.render(&wall_scene(), &m, Pose2::default(), 5, 3).unwrap());
    assert_ne!(f, cam.render(&wall_scene(), &m, Pose2::default(), 6, 3).unwrap());
    // Same frame whatever the thread count.
    let one =
        peregrine_kernels::par::with_threads(1, || cam.render(&wall_scene(), &m, Pose2::default(), 5, 3).unwrap());
    assert_eq!(f, one);
}

#[test]
fn range_limit_wrap_and_dropouts() {
    let far = Scene {
        objects: vec![Object::Plane { point: [6.1, 0.0, 0.0], normal: [1.0, 0.0, 0.0], albedo: 1.0 }],
        ..wall_scene()
    };
    let m = Mounting { tilt_deg: 0.0, ..Default::default() };
    let cam = clean_camera();
    let f = cam.render(&far, &m, Pose2::default(), 1, 0).unwrap();
    assert!(f.xyz.iter().all(|&v| v == 0.0), "beyond 5 m every pixel is invalid");
    let wrap = TofCamera { range_wrap: true, ..cam };
    let f = wrap.render(&far, &m, Pose2::default(), 1, 0).unwrap();
    let i = (72 * 176 + 88) * 3 + 2;
    // Centre pixel: range ≈ 6.0 wraps to ≈ 1.0 (the ray is 0.2° off axis).
    assert!((f.xyz[i] - 1.0).abs() < 0.01, "{}", f.xyz[i]);
    let drop = TofCamera { dropout_prob: 0.1, ..cam };
    let f = drop.render(&wall_scene(), &m, Pose2::default(), 1, 0).unwrap();
    let invalid = f.xyz.chunks(3).filter(|p| p[2] == 0.0).count() as f64 / (176.0 * 144.0);
    // Tolerance: binomial standard error of 25 344 pixels at p = 0.1 is 0.0019.
    assert!((invalid - 0.1).abs() < 0.01, "{invalid}");
}

#[test]
fn flying_pixels_appear_between_foreground_and_background() {
    let scene = Scene {
        objects: vec![
            Object::Plane { point: [4.0, 0.0, 0.0], normal: [-1.0, 0.0, 0.0], albedo: 0.8 },
            Object::Box { min: [2.0, -0.3, 0.0], max: [2.2, 0.3, 2.0], albedo: 0.8 },
        ],
        ..wall_scene()
    };
    let cam = TofCamera { flying_prob: 1.0, ..clean_camera() };
    let m = Mounting { tilt_deg: 0.0, ..Default::default() };
    let f = cam.render(&scene, &m, Pose2::default(), 1, 0).unwrap();
    let between = f.xyz.chunks(3).filter(|p| p[2] > 2.0 && p[2] < 3.8).count();
    assert!(between > 100, "{between} flying pixels");
    let clean = clean_camera().render(&scene, &m, Pose2::default(), 1, 0).unwrap();
    assert_eq!(clean.xyz.chunks(3).filter(|p| p[2] > 2.0 && p[2] < 3.8).count(), 0);
}

#[test]
fn the_laboratory_is_seen_and_scene_files_are_checked() {
    let lab = Scene::laboratory();
    let f = TofCamera::default()
        .render(&lab, &Mounting::default(), Trajectory::lab_loop(8).unwrap().poses[0], 1, 0)
        .unwrap();
    let valid = f.xyz.chunks(3).filter(|p| p[2] > 0.0).count() as f64 / (176.0 * 144.0);
    assert!(valid > 0.8, "valid share {valid}");
    let back = Scene::from_json(&lab.to_json(), Path::new("lab.json")).unwrap();
    // serde_json without `float_roundtrip` may move the last bit of a float: compare structure, not bits.
    assert_eq!((back.objects.len(), back.room, &back.name), (lab.objects.len(), lab.room, &lab.name));
    assert!(matches!(Scene::from_json("{\"objects\": [", Path::new("a.json")), Err(Error::Scene { .. })));
    assert!(matches!(Scene::from_json("{\"objects\": []}", Path::new("a.json")), Err(Error::Scene { .. })));
    let inverted = r#"{"objects": [{"type": "box", "min": [1, 1, 1], "max": [0, 2, 2]}]}"#;
    assert!(matches!(Scene::from_json(inverted, Path::new("a.json")), Err(Error::Scene { .. })));
    let ok = r#"{"objects": [{"type": "cylinder", "center": [1, 1], "z_min": 0, "z_max": 1, "radius": 0.2}]}"#;
    assert_eq!(Scene::from_json(ok, Path::new("a.json")).unwrap().objects.len(), 1);
}

#[test]
fn sequence_folder_round_trip_and_shape_errors() {
    let dir = std::env::temp_dir().join(format!("pg-tofseq-{}", std::process::id()));
    let cfg = SimConfig {
        scene: Scene::laboratory(),
        camera: TofCamera::default(),
        mounting: Mounting::default(),
        trajectory: Trajectory::lab_line(3).unwrap(),
        seed: 11,
    };
    let mut n = 0;
    write_sequence(&dir, &cfg, |_| n += 1).unwrap();
    assert_eq!(n, 3);
    let seq = Sequence::open(&dir).unwrap();
    assert_eq!(seq.len(), 3);
    let f = seq.frame(1).unwrap();
    assert_eq!(f, simulate_frames(&cfg).unwrap()[1]);
    let gt = seq.ground_truth.clone().unwrap();
    // Tolerance: TUM positions are written with 6 decimals.
    assert!((gt.poses[2].x - 6.5).abs() < 1e-6);
    peregrine_kernels::io::write_npy_array(dir.join("frames/000001_xyz.npy"), &[144, 176], &vec![0f32; 176 * 144])
        .unwrap();
    assert!(matches!(seq.frame(1), Err(Error::FrameShape { .. })));
    assert!(Scene::load(dir.join("scene.json")).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}
