//! End-to-end tests of the `peregrine` binary: every subcommand on small files in a temp dir, the JSON shapes of
//! `corners` and `bench`, and the error policy (one `error: …` line on stderr, exit 1 at run time, 2 for usage,
//! never a panic).
//!
//! These check the CLI's plumbing (arguments reach the library, outputs have the right size, dtype and shape), not
//! the kernels' numbers: those are checked against OpenCV by the kernel and golden tests. Where a value is
//! asserted it is one the CLI itself decides (dtype, size, JSON keys, a grey level the input fixes).

use std::path::{Path, PathBuf};

use peregrine::Image;
use peregrine::kernels::io::{self, AnyImage};

mod cli_support;
use cli_support::{Out, fails, run};

fn ok(args: &[&str]) -> Out {
    let o = run(args);
    assert_eq!(o.code, 0, "peregrine {args:?} failed: {}", o.stderr);
    o
}

/// A fresh temp dir per test.
fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("cli", name)
}

/// A 64×48 grey test picture with corners (checkerboard of 8-px squares plus a gradient).
fn grey_image() -> Image<u8> {
    Image::from_fn(64, 48, |x, y| if (x / 8 + y / 8) % 2 == 0 { 40 + (x as u8) } else { 200 - (y as u8) })
}

fn write_inputs(dir: &Path) -> (String, String) {
    let png = dir.join("in.png");
    io::save_png(&png, &grey_image()).unwrap();
    let npy = dir.join("in_f32.npy");
    io::write_npy(&npy, &grey_image().map(|v| f32::from(v) / 255.0)).unwrap();
    (png.to_string_lossy().into_owned(), npy.to_string_lossy().into_owned())
}

fn p(dir: &Path, name: &str) -> String {
    dir.join(name).to_string_lossy().into_owned()
}

#[test]
fn gray_converts_colour_with_opencv_formula() {
    let d = tmp("gray");
    let c = d.join("colour.png");
    // Pure red: OpenCV BGR2GRAY gives (255*9798 + 2^14) >> 15 = 76.
    image::RgbImage::from_pixel(5, 3, image::Rgb([255, 0, 0])).save(&c).unwrap();
    let out = p(&d, "g.png");
    ok(&["gray", c.to_str().unwrap(), "--out", &out]);
    let g = io::load_gray_u8(&out).unwrap();
    assert_eq!(g.size(), (5, 3));
    assert!(g.as_slice().iter().all(|&v| v == 76));
    // Without --out: a JSON summary.
    let o = ok(&["gray", c.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    assert_eq!((v["width"].as_u64(), v["height"].as_u64(), v["dtype"].as_str()), (Some(5), Some(3), Some("uint8")));
}

#[test]
fn equalize_writes_png_and_npy() {
    let d = tmp("eq");
    let (png, npy) = write_inputs(&d);
    ok(&["equalize", &png, "--out", &p(&d, "eq.png")]);
    assert_eq!(io::load_gray_u8(p(&d, "eq.png")).unwrap().size(), (64, 48));
    ok(&["equalize", &png, "--out", &p(&d, "eq.npy")]);
    assert!(matches!(io::load(p(&d, "eq.npy")).unwrap(), AnyImage::U8(_)));
    // f32 input is refused at run time (equalizeHist is 8-bit only).
    fails(&["equalize", &npy], 1);
}

#[test]
fn blur_keeps_dtype_and_size() {
    let d = tmp("blur");
    let (png, npy) = write_inputs(&d);
    ok(&["blur", &png, "--ksize", "5", "--out", &p(&d, "b.npy")]);
    assert!(matches!(io::load(p(&d, "b.npy")).unwrap(), AnyImage::U8(i) if i.size() == (64, 48)));
    ok(&["blur", &npy, "--ksize", "0", "--sigma", "1.6", "--border", "replicate", "--out", &p(&d, "bf.npy")]);
    assert!(matches!(io::load(p(&d, "bf.npy")).unwrap(), AnyImage::F32(i) if i.size() == (64, 48)));
    let u16p = p(&d, "in16.npy");
    io::write_npy(&u16p, &grey_image().map(|v| u16::from(v) * 200)).unwrap();
    ok(&["blur", &u16p, "--ksize", "3,5", "--sigma", "1", "--sigma-y", "2", "--out", &p(&d, "b16.npy")]);
    assert!(matches!(io::load(p(&d, "b16.npy")).unwrap(), AnyImage::U16(_)));
    ok(&["blur", &png, "--border", "constant:7", "--out", &p(&d, "bc.png")]);
}

#[test]
fn derivatives_choose_depth() {
    let d = tmp("deriv");
    let (png, npy) = write_inputs(&d);
    ok(&["sobel", &png, "--out", &p(&d, "sx.npy")]);
    assert!(matches!(io::load(p(&d, "sx.npy")).unwrap(), AnyImage::I16(i) if i.size() == (64, 48)));
    ok(&["sobel", &png, "--dx", "0", "--dy", "1", "--ksize", "5", "--depth", "f32", "--out", &p(&d, "sy.npy")]);
    assert!(matches!(io::load(p(&d, "sy.npy")).unwrap(), AnyImage::F32(_)));
    ok(&["sobel", &npy, "--scale", "-2", "--delta", "-1.5", "--out", &p(&d, "sf.npy")]);
    assert!(matches!(io::load(p(&d, "sf.npy")).unwrap(), AnyImage::F32(_)));
    ok(&["sobel", &png, "--out", &p(&d, "sx.png"), "--png-scale", "abs"]);
    ok(&["scharr", &png, "--dx", "0", "--dy", "1", "--out", &p(&d, "cy.npy")]);
    assert!(matches!(io::load(p(&d, "cy.npy")).unwrap(), AnyImage::I16(_)));
    ok(&["scharr", &npy, "--out", &p(&d, "cf.npy")]);
    // i16 output needs 8-bit input.
    fails(&["sobel", &npy, "--depth", "i16"], 1);
}

#[test]
fn corner_responses_are_f32() {
    let d = tmp("resp");
    let (png, npy) = write_inputs(&d);
    ok(&["harris", &png, "--block-size", "3", "--ksize", "3", "--k", "0.04", "--out", &p(&d, "h.npy")]);
    assert!(matches!(io::load(p(&d, "h.npy")).unwrap(), AnyImage::F32(i) if i.size() == (64, 48)));
    ok(&["min-eig", &npy, "--block-size", "5", "--ksize", "-1", "--out", &p(&d, "m.npy")]);
    assert!(matches!(io::load(p(&d, "m.npy")).unwrap(), AnyImage::F32(_)));
    ok(&["min-eig", &png, "--out", &p(&d, "m.png")]);
}

fn corner_list(stdout: &str) -> Vec<(f64, f64)> {
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("corners JSON");
    let obj = v.as_object().unwrap();
    assert_eq!(obj.keys().collect::<Vec<_>>(), ["corners"], "only a corners key");
    obj["corners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|pt| {
            let a = pt.as_array().unwrap();
            assert_eq!(a.len(), 2, "each corner is [x, y]");
            (a[0].as_f64().unwrap(), a[1].as_f64().unwrap())
        })
        .collect()
}

#[test]
fn corners_json_subpix_mask_and_draw() {
    let d = tmp("corners");
    let (png, npy) = write_inputs(&d);
    let o = ok(&["corners", &png, "--max-corners", "20", "--min-distance", "5"]);
    let pts = corner_list(&o.stdout);
    assert!(!pts.is_empty() && pts.len() <= 20, "{} corners", pts.len());
    assert!(pts.iter().all(|&(x, y)| (0.0..64.0).contains(&x) && (0.0..48.0).contains(&y)));
    // GFTT returns integer positions.
    assert!(pts.iter().all(|&(x, y)| x.fract() == 0.0 && y.fract() == 0.0));
    let draw = p(&d, "c.png");
    let o =
        ok(&["corners", &png, "--max-corners", "20", "--subpix-win", "3", "--criteria-count", "10", "--draw", &draw]);
    assert_eq!(corner_list(&o.stdout).len(), pts.len());
    let rgb = image::open(&draw).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (64, 48));
    assert!(rgb.as_rgb8().is_some(), "overlay is RGB");
    // A mask that is zero everywhere but the left half keeps only corners with x < 32.
    let mask = p(&d, "mask.png");
    io::save_png(&mask, &Image::from_fn(64, 48, |x, _| if x < 32 { 255 } else { 0 })).unwrap();
    let o = ok(&["corners", &png, "--mask", &mask, "--use-harris", "--k", "0.05"]);
    assert!(corner_list(&o.stdout).iter().all(|&(x, _)| x < 32.0));
    let o = ok(&["corners", &npy, "--subpix", "--subpix-zero-zone", "-1,-1", "--criteria-eps", "0.001"]);
    assert!(!corner_list(&o.stdout).is_empty());
}

#[test]
fn bench_prints_one_json_line_per_kernel() {
    let d = tmp("bench");
    let (png, _) = write_inputs(&d);
    // 128×96 and 96×72: the smallest sizes every entry accepts (StereoBM needs 64 disparities + a 15-px block).
    let o =
        ok(&["bench", "--image", &png, "--runs", "2", "--warmup", "0", "--sizes", "128x96,96x72", "--threads", "1,2"]);
    let lines: Vec<serde_json::Value> = o.stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let n_kernels = ok(&["bench", "--list"]).stdout.lines().count();
    assert_eq!(n_kernels, 23);
    assert_eq!(lines.len(), n_kernels * 2 * 2);
    for l in &lines {
        let o = l.as_object().unwrap();
        let mut keys: Vec<_> = o.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["height", "kernel", "median_ms", "runs", "threads", "width"]);
        assert!(l["median_ms"].as_f64().unwrap() >= 0.0);
        assert_eq!(l["runs"], 2);
    }
    assert_eq!((&lines[0]["width"], &lines[0]["height"], &lines[0]["threads"]), (&128.into(), &96.into(), &1.into()));
    assert_eq!(lines.last().unwrap()["width"], 96);
    // Default image (the repository's or the embedded photo), one kernel.
    let o = ok(&[
        "bench",
        "--runs",
        "2",
        "--warmup",
        "0",
        "--sizes",
        "64x48",
        "--threads",
        "1",
        "--kernels",
        "sobel_dx_i16",
    ]);
    assert_eq!(o.stdout.lines().count(), 1);
    let info: serde_json::Value = serde_json::from_str(ok(&["bench", "--info"]).stdout.trim()).unwrap();
    assert!(info["info"]["target_features"].is_array());
    fails(&["bench", "--kernels", "nope"], 2);
    fails(&["bench", "--sizes", "64"], 2);
    fails(&["bench", "--threads", "0"], 2);
}

#[test]
fn bad_input_is_one_line_and_no_panic() {
    let d = tmp("bad");
    let (png, _) = write_inputs(&d);
    let garbage = p(&d, "garbage.png");
    std::fs::write(&garbage, b"not an image").unwrap();
    // Runtime errors: exit 1.
    assert!(fails(&["blur", &p(&d, "missing.png")], 1).contains("missing.png"));
    fails(&["blur", &garbage], 1);
    fails(&["equalize", &p(&d, "missing.npy")], 1);
    fails(&["blur", &png, "--ksize", "4"], 1);
    fails(&["blur", &png, "--ksize", "0", "--sigma", "0"], 1);
    fails(&["blur", &png, "--ksize", "0", "--sigma", "-1"], 1);
    fails(&["sobel", &png, "--ksize", "4"], 1);
    fails(&["sobel", &png, "--dx", "0", "--dy", "0"], 1);
    fails(&["harris", &png, "--block-size", "0"], 1);
    fails(&["min-eig", &png, "--ksize", "2"], 1);
    fails(&["corners", &png, "--max-corners", "-1"], 1);
    fails(&["corners", &png, "--quality-level", "nan"], 1);
    let small_mask = p(&d, "small_mask.png");
    io::save_png(&small_mask, &Image::filled(3, 3, 255u8)).unwrap();
    fails(&["corners", &png, "--mask", &small_mask], 1);
    // Usage errors: exit 2.
    fails(&["blur", &png, "--bogus"], 2);
    fails(&["blur", &png, "--border", "wrap"], 2);
    fails(&["blur", &png, "--ksize", "x"], 2);
    fails(&["blur", &png, "--out", &p(&d, "x.jpg")], 2);
    fails(&["corners", &png, "--draw", &p(&d, "x.npy")], 2);
    fails(&["sobel", &png, "--depth", "u8"], 2);
    fails(&["nosuchcommand"], 2);
    fails(&["blur"], 2);
}

#[test]
fn every_subcommand_has_help_with_an_example() {
    for sub in [
        "gray", "equalize", "blur", "sobel", "scharr", "harris", "min-eig", "corners", "track", "pyr-down", "bench",
        "demo",
    ] {
        let o = ok(&[sub, "--help"]);
        assert!(o.stdout.contains("EXAMPLE"), "{sub} --help has no example");
        assert!(o.stdout.contains("Usage: peregrine"), "{sub}");
    }
    assert!(ok(&["bench", "--help"]).stdout.contains("\"median_ms\""));
    assert!(ok(&["--version"]).stdout.starts_with("peregrine "));
}

#[test]
fn demo_writes_its_outputs() {
    let d = tmp("demo");
    let out = p(&d, "demo-out");
    let o = ok(&["demo", "--out", &out]);
    assert!(o.stdout.contains("goodFeaturesToTrack") && o.stdout.contains("ToF localizer"), "{}", o.stdout);
    for f in [
        "gray.png",
        "equalized.png",
        "blur_5x5.png",
        "sobel_dx.png",
        "harris.png",
        "min_eig.png",
        "corners.png",
        "tof_top_view.png",
    ] {
        assert!(d.join("demo-out").join(f).is_file(), "{f} missing");
    }
    let json = std::fs::read_to_string(d.join("demo-out/corners.json")).unwrap();
    let n = corner_list(&json).len();
    assert!(n > 100 && n <= 500, "{n} corners on the demo photo");
}

/// A smooth textured 96×80 frame moved by (dx, dy) px (an analytic image, so the motion is known exactly).
fn moved(dx: f32, dy: f32) -> Image<u8> {
    let f = |x: f32, y: f32| 128.0 + 60.0 * (x * 0.21).sin() * (y * 0.17).cos() + 30.0 * (x * 0.07 + y * 0.11).cos();
    Image::from_fn(96, 80, |x, y| f(x as f32 - dx, y as f32 - dy).round() as u8)
}

#[test]
fn track_prints_prev_next_status_err_and_draws() {
    let d = tmp("track");
    let (a, b) = (p(&d, "a.png"), p(&d, "b.png"));
    io::save_png(&a, &moved(0.0, 0.0)).unwrap();
    io::save_png(&b, &moved(1.0, 2.0)).unwrap();
    let o = ok(&["track", &a, &b, "--max-corners", "20", "--min-distance", "5", "--draw", &p(&d, "t.png")]);
    let v: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    let n = v["prev"].as_array().unwrap().len();
    assert!(n > 0);
    for k in ["next", "status", "err"] {
        assert_eq!(v[k].as_array().unwrap().len(), n, "{k}");
    }
    // Interior points follow the known motion (1, 2) to within the 8-bit rounding of the frames: 0.2 px.
    let mut moved_ok = 0;
    for i in 0..n {
        let (pp, q) = (&v["prev"][i], &v["next"][i]);
        let (px, py) = (pp[0].as_f64().unwrap(), pp[1].as_f64().unwrap());
        if v["status"][i] == 1 && (15.0..80.0).contains(&px) && (15.0..64.0).contains(&py) {
            let (ex, ey) = (q[0].as_f64().unwrap() - px - 1.0, q[1].as_f64().unwrap() - py - 2.0);
            assert!(ex.hypot(ey) < 0.2, "point {i}: flow error {ex}, {ey}");
            moved_ok += 1;
        }
    }
    assert!(moved_ok > 0, "no interior point tracked");
    let drawn = image::open(p(&d, "t.png")).unwrap().to_rgb8();
    assert_eq!(drawn.dimensions(), (96, 80));
    assert!(drawn.pixels().any(|px| px.0 == [32, 220, 32]), "no arrow drawn");

    // --points reads what `corners` prints; --use-initial-flow reads {"next": ...}; a point outside gets status 0.
    let pts = p(&d, "pts.json");
    std::fs::write(&pts, r#"{"corners": [[40.0, 40.0], [-50.0, 10.0]]}"#).unwrap();
    let guess = p(&d, "guess.json");
    std::fs::write(&guess, r#"{"next": [[41.0, 42.0], [-50.0, 10.0]]}"#).unwrap();
    let o = ok(&[
        "track",
        &a,
        &b,
        "--points",
        &pts,
        "--use-initial-flow",
        &guess,
        "--win-size",
        "15,9",
        "--max-level",
        "1",
    ]);
    let v: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    assert_eq!(v["status"], serde_json::json!([1, 0]));
    let corners_out = ok(&["corners", &a, "--max-corners", "5"]);
    std::fs::write(&pts, corners_out.stdout).unwrap();
    let o = ok(&["track", &a, &b, "--points", &pts]);
    let v: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    assert_eq!(v["prev"].as_array().unwrap().len(), 5);
}

#[test]
fn track_and_pyr_down_bad_input_is_one_line() {
    let d = tmp("track_bad");
    let (a, b, small) = (p(&d, "a.png"), p(&d, "b.png"), p(&d, "s.png"));
    io::save_png(&a, &moved(0.0, 0.0)).unwrap();
    io::save_png(&b, &moved(1.0, 0.0)).unwrap();
    io::save_png(&small, &grey_image()).unwrap();
    fails(&["track", &a, &small], 1); // different sizes
    fails(&["track", &a, &b, "--win-size", "4"], 1); // even window
    fails(&["track", &a, &b, "--win-size", "1"], 1); // window < 3
    fails(&["track", &a, &b, "--max-level", "-1"], 1);
    fails(&["track", &a, &b, "--criteria-eps", "-1"], 1);
    fails(&["track", &a, &b, "--min-eig-threshold", "nan"], 1);
    fails(&["track", &a, &b, "--criteria-count", "-3"], 2); // not a u32: usage error
    let pts = p(&d, "pts.json");
    std::fs::write(&pts, r#"{"points": [[1, 2]]}"#).unwrap();
    fails(&["track", &a, &b, "--points", &pts], 1); // wrong shape
    std::fs::write(&pts, "not json").unwrap();
    fails(&["track", &a, &b, "--points", &pts], 1);
    fails(&["track", &a, &b, "--points", &p(&d, "missing.json")], 1);
    fails(&["track", &a, &p(&d, "missing.png")], 1);
    fails(&["track", &a, &b, "--draw", &p(&d, "x.jpg")], 2); // checked before any work, as `corners --draw`
    // pyr-down halves (rounding up) and keeps the dtype.
    ok(&["pyr-down", &small, "--out", &p(&d, "h.png")]);
    assert_eq!(io::load_gray_u8(p(&d, "h.png")).unwrap().size(), (32, 24));
    fails(&["pyr-down", &p(&d, "missing.png")], 1);
}
