//! End-to-end tests of `peregrine sim tof`, `peregrine tof map` and `peregrine tof locate`, and of the bad-input
//! cases of issue 7 through the command line: frames of the wrong shape, all-invalid depth, NaN/inf coordinates
//! (skipped and counted), an empty map, frames with fewer than two usable corners ("not localized"), scene files
//! that do not parse or describe nothing. Every failure must be one `error: …` line, never a panic.
//!
//! One mapping run (180 frames, 2 loops of the laboratory) is simulated and mapped once and shared by the tests.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use peregrine::kernels::io::{read_npy_array, write_npy_array};
use peregrine::localize::sim::Trajectory;
use peregrine::localize::tof::{TofMap, TofParams, mapfile};

mod cli_support;
use cli_support::{fails, run};

fn ok(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert_eq!(o.code, 0, "peregrine {args:?} failed: {}", o.stderr);
    serde_json::from_str(o.stdout.trim()).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {}", o.stdout))
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("cli-tof", name)
}

/// The shared mapping run: (folder, map file).
fn mapped() -> &'static (PathBuf, PathBuf) {
    static MAP: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    MAP.get_or_init(|| {
        let d = tmp("map");
        let path = Trajectory::concat(&[
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, true, 0.0).unwrap(),
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, false, 0.0).unwrap(),
        ]);
        let tum = d.join("mapping.tum");
        std::fs::write(&tum, path.to_tum()).unwrap();
        let seq = d.join("seq");
        let v = ok(&["sim", "tof", "--trajectory", &s(&tum), "--seed", "5", "--out", &s(&seq)]);
        assert_eq!(v["frames"], 180);
        let map = d.join("lab.map");
        let v = ok(&["tof", "map", &s(&seq), "--out", &s(&map)]);
        assert!(v["relations"]["invariant"].as_u64().unwrap() > 1000, "{v}");
        (seq, map)
    })
}

/// A 20-frame test run on a loop 10 cm inside the mapping loop, other seed.
fn test_seq(name: &str) -> PathBuf {
    let d = tmp(name);
    let tum = d.join("test.tum");
    std::fs::write(&tum, Trajectory::ellipse([4.0, 3.0], [1.9, 1.1], 20, true, 0.37).unwrap().to_tum()).unwrap();
    let seq = d.join("seq");
    ok(&["sim", "tof", "--trajectory", &s(&tum), "--seed", "6", "--out", &s(&seq)]);
    seq
}

#[test]
fn simulate_map_locate_and_plot() {
    let (_, map) = mapped();
    let seq = test_seq("e2e");
    let d = seq.parent().unwrap();
    let (est, plot) = (d.join("est.tum"), d.join("top.png"));
    let v = ok(&["tof", "locate", &s(&seq), "--map", &s(map), "--out", &s(&est), "--plot", &s(&plot)]);
    let m = &v["metrics"];
    // Tolerances as the library's end-to-end test (a 180-frame map, smaller than the evaluation's 480):
    // at least 80 % of the frames localized, median error under 10 cm and 3°.
    assert!(m["localized_share"].as_f64().unwrap() >= 0.8, "{v}");
    assert!(m["pos_median"].as_f64().unwrap() < 0.10 && m["yaw_median_deg"].as_f64().unwrap() < 3.0, "{v}");
    assert_eq!(v["frames"], 20);
    let localized = v["localized"].as_u64().unwrap() as usize;
    let tum = std::fs::read_to_string(&est).unwrap();
    assert_eq!(tum.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()).count(), localized);
    let img = image::open(&plot).unwrap();
    assert!(img.width() >= 400 && img.height() >= 300, "{}x{}", img.width(), img.height());
    // The paper's variant runs on the same folder and reports its (poorer) figures in the same shape.
    let v = ok(&["tof", "locate", &s(&seq), "--map", &s(map), "--variant", "faithful", "--out", &s(&est)]);
    assert_eq!(v["variant"], "faithful");
    assert!(v["metrics"]["localized_share"].is_number());
}

/// Overwrites frame `i` of `seq` with `xyz` (shape `shape`).
fn put_frame(seq: &Path, i: usize, shape: &[u64], xyz: &[f32]) {
    write_npy_array(seq.join(format!("frames/{i:06}_xyz.npy")), shape, xyz).unwrap();
}

fn frame(seq: &Path, i: usize) -> Vec<f32> {
    read_npy_array(seq.join(format!("frames/{i:06}_xyz.npy"))).unwrap().data.iter().map(|&v| v as f32).collect()
}

#[test]
fn bad_frames_are_counted_or_refused() {
    let (_, map) = mapped();
    let seq = test_seq("bad-frames");
    let est = seq.parent().unwrap().join("est.tum");
    let n = 176 * 144;
    // Frame 0: all-invalid depth. Frame 1: 100 NaN / inf coordinates. Frame 2: a flat wall, no corner.
    put_frame(&seq, 0, &[144, 176, 3], &vec![0.0; 3 * n]);
    let mut f1 = frame(&seq, 1);
    for k in 0..100 {
        f1[3 * (k * 97 % n) + k % 3] = if k % 2 == 0 { f32::NAN } else { f32::INFINITY };
    }
    put_frame(&seq, 1, &[144, 176, 3], &f1);
    let wall: Vec<f32> = (0..n).flat_map(|_| [0.0, 0.0, 2.0]).collect();
    put_frame(&seq, 2, &[144, 176, 3], &wall);
    let v = ok(&["tof", "locate", &s(&seq), "--map", &s(map), "--out", &s(&est)]);
    assert_eq!(v["not_localized"]["all_invalid_depth"], 1, "{v}");
    assert_eq!(v["nonfinite_pixels_skipped"], 100, "{v}");
    assert!(v["not_localized"]["few_corners"].as_u64().unwrap() >= 1, "{v}");
    // Nothing non-finite reaches a pose.
    let tum = std::fs::read_to_string(&est).unwrap();
    let rows = tum.lines().filter(|l| !l.starts_with('#'));
    assert!(rows.flat_map(str::split_whitespace).all(|w| w.parse::<f64>().is_ok_and(f64::is_finite)), "{tum}");
    // A frame of the wrong shape is an error naming the frame.
    put_frame(&seq, 3, &[144, 176, 2], &vec![1.0; 2 * n]);
    let e = fails(&["tof", "locate", &s(&seq), "--map", &s(map), "--out", &s(&est)], 1);
    assert!(e.contains("000003_xyz.npy") && e.contains("shape"), "{e}");
    // A mapping run whose frames all lack depth gives no map.
    let dead = test_seq("dead");
    for i in 0..20 {
        put_frame(&dead, i, &[144, 176, 3], &vec![0.0; 3 * n]);
    }
    let e = fails(&["tof", "map", &s(&dead), "--out", &s(&dead.join("x.map"))], 1);
    assert!(e.contains("empty"), "{e}");
    assert!(!dead.join("x.map").exists());
}

#[test]
fn bad_maps_and_scenes_are_refused() {
    let (mseq, map) = mapped();
    let d = tmp("bad-maps");
    let est = s(&d.join("est.tum"));
    let empty = d.join("empty.map");
    mapfile::save(&empty, &TofMap::new(), &TofParams::default()).unwrap();
    let e = fails(&["tof", "locate", &s(mseq), "--map", &s(&empty), "--out", &est], 1);
    assert!(e.contains("empty"), "{e}");
    let bytes = std::fs::read(map).unwrap();
    let cut = d.join("cut.map");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = fails(&["tof", "locate", &s(mseq), "--map", &s(&cut), "--out", &est], 1);
    assert!(e.contains("truncated"), "{e}");
    fails(&["tof", "locate", &s(mseq), "--map", &s(map), "--variant", "other", "--out", &est], 2);
    fails(&["tof", "locate", &s(&d), "--map", &s(map), "--out", &est], 1);
    // Scenes: not JSON, no object; a missing file.
    let out = s(&d.join("seq"));
    for (name, text, why) in
        [("garbage.json", "{not json", "does not parse"), ("nothing.json", r#"{"objects": []}"#, "describes nothing")]
    {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let e = fails(&["sim", "tof", "--scene", &s(&p), "--frames", "2", "--out", &out], 1);
        assert!(e.contains(why), "{e}");
    }
    fails(&["sim", "tof", "--scene", &s(&d.join("missing.json")), "--out", &out], 1);
    fails(&["sim", "tof", "--frames", "0", "--out", &out], 2);
    fails(&["sim", "tof", "--noise", "-0.01", "--out", &out], 2);
    let bad_tum = d.join("bad.tum");
    std::fs::write(&bad_tum, "0 1 2\n").unwrap();
    fails(&["sim", "tof", "--trajectory", &s(&bad_tum), "--out", &out], 1);
}
