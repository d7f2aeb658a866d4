//! `peregrine stereo`: dense disparity (StereoBM) of a rectified pair, or the sparse matcher on given points.
//!
//! ```text
//! dense:  disp = stereo_bm(LEFT, RIGHT, params)  ->  --out DISP.npy (int16, 16 × disparity, as OpenCV)
//!                                                   --png DISP.png (colour map of valid pixels + legend bar)
//! sparse: --points FILE.json {"corners": [[x, y], ...]}  ->  JSON per point: disparity, depth (with --rig), confidence
//! ```
//! `--algo sgbm | sgbm-3way` runs StereoSGBM (MODE_SGBM / MODE_SGBM_3WAY) instead; the flags that both matchers
//! share take each matcher's own OpenCV default when not given (BM: block 15 as the bench, cap 31, uniqueness 15,
//! disp12MaxDiff −1; SGBM: block 5, cap 0, uniqueness 0, disp12MaxDiff 0, and `--p1`/`--p2` 0 = OpenCV's rule).

use std::path::PathBuf;

use peregrine::kernels::{Image, io};
use peregrine::stereo::bm::{PreFilterType, StereoBmParams, stereo_bm};
use peregrine::stereo::rig::StereoRig;
use peregrine::stereo::sgbm::{SgbmMode, StereoSgbm};
use peregrine::stereo::sparse::{SparseParams, match_points};

use super::CliError;

/// `peregrine stereo` arguments (StereoBM parameters keep OpenCV's names and defaults, except block 15).
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLES:\n  peregrine stereo left.png right.png --out disp.npy --png disp.png\n  \
peregrine stereo left.png right.png --points pts.json --rig rig.json")]
pub struct StereoArgs {
    /// Left image (rectified; colour is converted to grey).
    left: PathBuf,
    /// Right image, same size.
    right: PathBuf,
    /// Matcher: bm, sgbm or sgbm-3way.
    #[arg(long, default_value = "bm")]
    algo: String,
    /// numDisparities (positive multiple of 16).
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    num_disparities: i32,
    /// blockSize (odd; BM 5..=255, default 15; SGBM default 5).
    #[arg(long, allow_negative_numbers = true)]
    block_size: Option<i32>,
    /// minDisparity.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    min_disparity: i32,
    /// preFilterType: xsobel or normalized.
    #[arg(long, default_value = "xsobel")]
    pre_filter_type: String,
    /// preFilterSize (odd, 5..=255).
    #[arg(long, default_value_t = 9, allow_negative_numbers = true)]
    pre_filter_size: i32,
    /// preFilterCap (BM 1..=63, default 31; SGBM 0..=63, default 0).
    #[arg(long, allow_negative_numbers = true)]
    pre_filter_cap: Option<i32>,
    /// textureThreshold.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    texture_threshold: i32,
    /// uniquenessRatio (percent; BM default 15, SGBM default 0).
    #[arg(long, allow_negative_numbers = true)]
    uniqueness_ratio: Option<i32>,
    /// speckleWindowSize (0 = off).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    speckle_window_size: i32,
    /// speckleRange (BM: in 1/16 px, as OpenCV; SGBM: in px).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    speckle_range: i32,
    /// disp12MaxDiff (BM default −1 = off; SGBM default 0, which behaves as 1).
    #[arg(long, allow_negative_numbers = true)]
    disp12_max_diff: Option<i32>,
    /// SGBM P1 (0 = OpenCV's default rule).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    p1: i32,
    /// SGBM P2 (0 = OpenCV's default rule).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    p2: i32,
    /// Output disparity .npy (int16, 16 × disparity).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Colour-mapped PNG of the disparity, with a legend bar (min → max disparity, left → right) at the bottom.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Sparse mode: JSON {"corners": [[x, y], ...]} of left-image points.
    #[arg(long)]
    points: Option<PathBuf>,
    /// Rig JSON {"f", "cx", "cy", "baseline", "doffs"} for depths in sparse mode.
    #[arg(long)]
    rig: Option<PathBuf>,
}

fn rt<E: std::fmt::Display>(e: E) -> CliError {
    CliError::Runtime(e.to_string())
}

/// A blue → cyan → yellow → red ramp of t in [0, 1].
fn ramp(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let c = |a: f64| (a.clamp(0.0, 1.0) * 255.0).round() as u8;
    [c(1.5 - (4.0 * t - 3.0).abs()), c(1.5 - (4.0 * t - 2.0).abs()), c(1.5 - (4.0 * t - 1.0).abs())]
}

fn colour_png(path: &PathBuf, d: &Image<i16>, invalid: i16) -> Result<(), CliError> {
    let (w, h) = d.size();
    let valid: Vec<i16> = d.as_slice().iter().copied().filter(|&v| v != invalid).collect();
    let (lo, hi) = match (valid.iter().min(), valid.iter().max()) {
        (Some(&a), Some(&b)) => (a, b),
        _ => (0, 0),
    };
    let span = (f64::from(hi) - f64::from(lo)).max(1.0);
    let bar = (h / 20).max(8);
    let mut img = image::RgbImage::new(w as u32, (h + bar) as u32);
    for y in 0..h {
        for x in 0..w {
            let v = d.row(y)[x];
            let px = if v == invalid { [0, 0, 0] } else { ramp((f64::from(v) - f64::from(lo)) / span) };
            img.put_pixel(x as u32, y as u32, image::Rgb(px));
        }
    }
    for y in h..h + bar {
        for x in 0..w {
            img.put_pixel(x as u32, y as u32, image::Rgb(ramp(x as f64 / (w.max(2) - 1) as f64)));
        }
    }
    img.save(path).map_err(rt)?;
    eprintln!(
        "{}: legend bar = disparity {:.2} px (left) .. {:.2} px (right); black = invalid",
        path.display(),
        f64::from(lo) / 16.0,
        f64::from(hi) / 16.0
    );
    Ok(())
}

/// Runs `peregrine stereo`.
pub fn run(a: &StereoArgs) -> Result<(), CliError> {
    let sgbm_mode = match a.algo.as_str() {
        "bm" => None,
        "sgbm" => Some(SgbmMode::Sgbm),
        "sgbm-3way" => Some(SgbmMode::ThreeWay),
        other => return Err(CliError::Usage(format!("--algo {other}: use bm, sgbm or sgbm-3way"))),
    };
    let l = io::load_gray_u8(&a.left)?;
    let r = io::load_gray_u8(&a.right)?;
    if let Some(pts) = &a.points {
        let text = std::fs::read_to_string(pts).map_err(|e| CliError::Runtime(format!("{}: {e}", pts.display())))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(rt)?;
        let list = v["corners"]
            .as_array()
            .ok_or_else(|| CliError::Runtime("--points: expected {\"corners\": [[x, y], ...]}".into()))?;
        let mut p = Vec::with_capacity(list.len());
        for c in list {
            match (c[0].as_f64(), c[1].as_f64()) {
                (Some(x), Some(y)) => p.push([x as f32, y as f32]),
                _ => return Err(CliError::Runtime(format!("--points: bad point {c}"))),
            }
        }
        let rig = match &a.rig {
            Some(path) => Some(StereoRig::from_json(&std::fs::read_to_string(path).map_err(rt)?).map_err(rt)?),
            None => None,
        };
        let sp = SparseParams {
            min_disparity: a.min_disparity,
            max_disparity: a.min_disparity + a.num_disparities - 1,
            ..SparseParams::default()
        };
        let m = match_points(l.view(), r.view(), &p, &sp).map_err(rt)?;
        let rows: Vec<serde_json::Value> = p
            .iter()
            .zip(&m)
            .map(|(pt, mm)| {
                let depth = match (rig, mm.disparity) {
                    (Some(rig), Some(d)) => rig.depth(f64::from(d)).ok(),
                    _ => None,
                };
                serde_json::json!({"x": pt[0], "y": pt[1], "disparity": mm.disparity, "depth": depth, "confidence": mm.confidence})
            })
            .collect();
        println!("{}", serde_json::json!({ "points": rows }));
        return Ok(());
    }
    if a.out.is_none() && a.png.is_none() {
        return Err(CliError::Usage("give --out DISP.npy and/or --png DISP.png (or --points FILE.json)".into()));
    }
    let (d, invalid) = match sgbm_mode {
        Some(mode) => dense_sgbm(a, mode, &l, &r)?,
        None => dense_bm(a, &l, &r)?,
    };
    if let Some(out) = &a.out {
        io::write_npy(out, &d)?;
    }
    if let Some(png) = &a.png {
        colour_png(png, &d, invalid)?;
    }
    let valid = d.as_slice().iter().filter(|&&v| v != invalid).count();
    println!(
        "{}",
        serde_json::json!({"width": d.width(), "height": d.height(), "valid": valid, "invalid_value": invalid})
    );
    Ok(())
}

/// StereoSGBM with the flags given and OpenCV's Python defaults for the others.
fn dense_sgbm(a: &StereoArgs, mode: SgbmMode, l: &Image<u8>, r: &Image<u8>) -> Result<(Image<i16>, i16), CliError> {
    let m = StereoSgbm {
        min_disparity: a.min_disparity,
        num_disparities: a.num_disparities,
        block_size: a.block_size.unwrap_or(5),
        p1: a.p1,
        p2: a.p2,
        disp12_max_diff: a.disp12_max_diff.unwrap_or(0),
        pre_filter_cap: a.pre_filter_cap.unwrap_or(0),
        uniqueness_ratio: a.uniqueness_ratio.unwrap_or(0),
        speckle_window_size: a.speckle_window_size,
        speckle_range: a.speckle_range,
        mode,
    };
    let d = m.compute(l.view(), r.view()).map_err(rt)?;
    // OpenCV's invalid value, (minDisparity − 1)·16, for a range compute() accepted.
    let invalid = ((a.min_disparity - 1) * 16) as i16;
    Ok((d, invalid))
}

/// StereoBM with the flags given and OpenCV's defaults for the others (block 15).
fn dense_bm(a: &StereoArgs, l: &Image<u8>, r: &Image<u8>) -> Result<(Image<i16>, i16), CliError> {
    let pre_filter_type = match a.pre_filter_type.as_str() {
        "xsobel" => PreFilterType::XSobel,
        "normalized" | "normalized_response" => PreFilterType::NormalizedResponse,
        other => return Err(CliError::Usage(format!("--pre-filter-type {other}: use xsobel or normalized"))),
    };
    let p = StereoBmParams {
        min_disparity: a.min_disparity,
        num_disparities: a.num_disparities,
        block_size: a.block_size.unwrap_or(15),
        pre_filter_type,
        pre_filter_size: a.pre_filter_size,
        pre_filter_cap: a.pre_filter_cap.unwrap_or(31),
        texture_threshold: a.texture_threshold,
        uniqueness_ratio: a.uniqueness_ratio.unwrap_or(15),
        speckle_window_size: a.speckle_window_size,
        speckle_range: a.speckle_range,
        disp12_max_diff: a.disp12_max_diff.unwrap_or(-1),
    };
    let d = stereo_bm(l.view(), r.view(), &p).map_err(rt)?;
    Ok((d, p.invalid_value()))
}
