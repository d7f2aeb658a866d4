//! End-to-end tests of `peregrine stereo`: the dense matchers (BM, SGBM, 3WAY) write OpenCV's int16 ×16 map with
//! the right size and invalid value, `--png` writes a picture, the sparse mode prints one JSON row per point, and bad
//! parameters are one `error:` line. The disparities themselves are checked bit-exactly by the golden test.

use std::path::PathBuf;

use peregrine::kernels::io::{self, AnyImage};

mod cli_support;
use cli_support::run;

fn fixture(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/inputs").join(name).display().to_string()
}

/// A fresh scratch folder per test (`cli_support::tmp` empties it, so tests running in parallel need their own).
fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("cli-stereo", name)
}

#[test]
fn dense_matchers_write_opencv_maps() {
    let d = tmp("dense_matchers_write_opencv_maps");
    let (l, r) = (fixture("moto_pair_left_256x192.png"), fixture("moto_pair_right_256x192.png"));
    for (algo, block) in [("bm", "15"), ("sgbm", "5"), ("sgbm-3way", "5")] {
        let out = d.join(format!("{algo}.npy")).display().to_string();
        let png = d.join(format!("{algo}.png")).display().to_string();
        let o = run(&[
            "stereo",
            &l,
            &r,
            "--algo",
            algo,
            "--num-disparities",
            "32",
            "--block-size",
            block,
            "--out",
            &out,
            "--png",
            &png,
        ]);
        assert_eq!(o.code, 0, "{algo}: {}", o.stderr);
        let v: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
        assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(256), Some(192)), "{algo}");
        assert_eq!(v["invalid_value"], -16, "{algo}: OpenCV's (minDisparity - 1) * 16");
        assert!(v["valid"].as_u64().unwrap() > 1000, "{algo}: a real pair has many valid pixels: {v}");
        match io::read_npy(&out).unwrap() {
            AnyImage::I16(img) => assert_eq!(img.size(), (256, 192)),
            other => panic!("{algo}: expected int16, got {:?}", other.depth()),
        }
        assert!(std::fs::metadata(&png).unwrap().len() > 0);
    }
}

#[test]
fn sparse_mode_prints_one_row_per_point() {
    // Corners of the real pair; a point outside the image gets no disparity (null), never an error.
    let d = tmp("sparse_mode_prints_one_row_per_point");
    let (l, r) = (fixture("moto_pair_left_256x192.png"), fixture("moto_pair_right_256x192.png"));
    let pts = d.join("pts.json");
    let corners = run(&["corners", &l, "--max-corners", "60"]);
    assert_eq!(corners.code, 0, "{}", corners.stderr);
    let mut v: serde_json::Value = serde_json::from_str(corners.stdout.trim()).unwrap();
    v["corners"].as_array_mut().unwrap().push(serde_json::json!([-50.0, 10.0]));
    std::fs::write(&pts, v.to_string()).unwrap();
    // 64 disparities: this crop's disparities reach past 32 (with 32 the matcher rightly finds none).
    let o = run(&["stereo", &l, &r, "--num-disparities", "64", "--points", &pts.display().to_string()]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let out: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    let rows = out["points"].as_array().unwrap();
    assert_eq!(rows.len(), v["corners"].as_array().unwrap().len());
    let found = rows.iter().filter(|r| r["disparity"].is_number()).count();
    assert!(found >= 10, "a real pair: most corners get a disparity ({found} of {})", rows.len());
    assert!(rows.last().unwrap()["disparity"].is_null(), "the outside point has none");
    for r in rows.iter().filter(|r| r["disparity"].is_number()) {
        let dd = r["disparity"].as_f64().unwrap();
        assert!((0.0..=63.0).contains(&dd), "within the searched range: {r}");
    }
}

#[test]
fn bad_stereo_parameters_are_one_line() {
    let (l, r) = (fixture("moto_pair_left_256x192.png"), fixture("moto_pair_right_256x192.png"));
    let out = tmp("bad_stereo_parameters_are_one_line").join("x.npy").display().to_string();
    for args in [
        vec!["--num-disparities", "20"],
        vec!["--block-size", "4"],
        vec!["--algo", "sgbm", "--block-size", "4"],
        vec!["--algo", "nope"],
        vec!["--pre-filter-cap", "64"],
    ] {
        let mut all = vec!["stereo", &l, &r, "--out", &out];
        all.extend(args.iter().copied());
        let o = run(&all);
        assert_ne!(o.code, 0, "{args:?} must fail");
        assert!(!o.stderr.contains("panicked"), "{args:?}: {}", o.stderr);
        assert_eq!(o.stderr.lines().count(), 1, "{args:?}: {}", o.stderr);
        assert!(o.stderr.starts_with("error: "), "{args:?}: {}", o.stderr);
    }
}

#[test]
fn bench_times_the_stereo_entries_on_a_given_pair_at_its_size() {
    let (l, r) = (fixture("moto_pair_left_256x192.png"), fixture("moto_pair_right_256x192.png"));
    let pair = format!("{l},{r}");
    let o = run(&[
        "bench",
        "--stereo",
        &pair,
        "--kernels",
        "stereo_bm,stereo_sgbm_3way,sobel_dx_i16",
        "--sizes",
        "64x48",
        "--threads",
        "1,2",
        "--runs",
        "1",
        "--warmup",
        "0",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let lines: Vec<serde_json::Value> = o.stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    // sobel at 64x48 (two thread counts), then the two stereo entries at the pair's own size (two thread counts).
    assert_eq!(lines.len(), 2 + 4, "{}", o.stdout);
    for v in &lines {
        let size = (v["width"].as_u64().unwrap(), v["height"].as_u64().unwrap());
        if v["kernel"].as_str().unwrap().starts_with("stereo_") {
            assert_eq!(size, (256, 192), "{v}");
        } else {
            assert_eq!(size, (64, 48), "{v}");
        }
    }
    // A pair of two sizes, a missing file and a malformed list are refused with one line.
    let small = fixture("camera_192x144.png");
    for (bad, code) in [(format!("{l},{small}"), 2), (format!("{l},/nonexistent.png"), 1), (l.clone(), 2)] {
        let o = run(&["bench", "--stereo", &bad, "--kernels", "stereo_bm", "--runs", "1"]);
        assert_eq!(o.code, code, "{bad}: {}", o.stderr);
        assert_eq!(o.stderr.lines().count(), 1, "{bad}: {}", o.stderr);
    }
}
