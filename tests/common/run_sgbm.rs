//! StereoSGBM golden cases: `stereo_sgbm` with OpenCV's parameters (Rust names), inputs left and right.

use std::path::Path;

use peregrine::stereo::sgbm::{SgbmMode, StereoSgbm};
use serde_json::Value;

use super::run::{Dense, Output, R, i32_of, load_input, want_u8};

pub fn run(fixtures: &Path, p: &Value, inputs: &[String]) -> R<Output> {
    let [l, r] = inputs else { return Err("stereo_sgbm: needs two inputs".into()) };
    let (l, r) = (load_input(fixtures, l)?, load_input(fixtures, r)?);
    let (l, r) = (want_u8(&l, "stereo_sgbm")?, want_u8(&r, "stereo_sgbm")?);
    let i = |k: &str| i32_of(p, k);
    let mode = match p.get("mode").and_then(Value::as_str) {
        Some("sgbm") => SgbmMode::Sgbm,
        Some("3way") => SgbmMode::ThreeWay,
        other => return Err(format!("stereo_sgbm: unknown mode {other:?}")),
    };
    let m = StereoSgbm {
        min_disparity: i("min_disparity")?,
        num_disparities: i("num_disparities")?,
        block_size: i("block_size")?,
        p1: i("p1")?,
        p2: i("p2")?,
        disp12_max_diff: i("disp12_max_diff")?,
        pre_filter_cap: i("pre_filter_cap")?,
        uniqueness_ratio: i("uniqueness_ratio")?,
        speckle_window_size: i("speckle_window_size")?,
        speckle_range: i("speckle_range")?,
        mode,
    };
    let d = m.compute(l.view(), r.view()).map_err(|e| e.to_string())?;
    Ok(Output::Dense(Dense::from_image(&d)))
}
