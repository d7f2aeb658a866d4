//! `peregrine track` (cv2.calcOpticalFlowPyrLK between two images) and `peregrine pyr-down` (cv2.pyrDown).
//!
//! ```text
//! prev, next = load_gray_u8(PREV), load_gray_u8(NEXT)
//! pts  = --points FILE.json ({"corners": [[x, y], ...]}, as `peregrine corners` prints)
//!        or good_features_to_track(prev, --max-corners, --quality-level, --min-distance)
//! out  = calc_optical_flow_pyr_lk(prev, next, pts, guesses?, {win, max level, criteria, min eig threshold})
//! print {"prev": [[x, y]...], "next": [[x, y]...], "status": [1, 0, ...], "err": [...]}
//! --draw: arrows prev → next over NEXT (green tracked, red lost)
//! ```
//! Every parameter is validated by the library (window sides odd ≥ 3, max level ≥ 0, criteria ranges, equal image
//! sizes, finite points); the CLI reports its error on one line.

use std::path::{Path, PathBuf};

use peregrine::kernels::TermCriteria;
use peregrine::kernels::features::GfttParams;
use peregrine::kernels::flow::{LkParams, calc_optical_flow_pyr_lk};
use peregrine::kernels::io::{self, AnyImage};
use peregrine::kernels::pyramid;

use super::CliError;
use super::args::parse_usize_pair;
use super::draw::Canvas;
use super::ops::IoArgs;
use super::output::check_png;

/// `peregrine track` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "OUTPUT: one JSON object on stdout,\n  \
{\"prev\": [[x, y], ...], \"next\": [[x, y], ...], \"status\": [1, 0, ...], \"err\": [...]}\n\n\
EXAMPLES:\n  peregrine track a.png b.png --max-corners 500 --min-distance 7 --draw tracks.png\n  \
peregrine corners a.png > pts.json && peregrine track a.png b.png --points pts.json --win-size 15 --max-level 2")]
pub struct TrackArgs {
    /// First frame (colour is converted to grey).
    prev: PathBuf,
    /// Second frame, same size.
    next: PathBuf,
    /// Points to track: a JSON file {"corners": [[x, y], ...]} (what `peregrine corners` prints). Without it the
    /// points are goodFeaturesToTrack corners of PREV (see --max-corners, --quality-level, --min-distance).
    #[arg(long, conflicts_with_all = ["max_corners", "quality_level", "min_distance"])]
    points: Option<PathBuf>,
    /// goodFeaturesToTrack: maximum corners (0 = no limit) [default: 500].
    #[arg(long, allow_negative_numbers = true)]
    max_corners: Option<i32>,
    /// goodFeaturesToTrack: quality level [default: 0.01].
    #[arg(long, allow_negative_numbers = true)]
    quality_level: Option<f64>,
    /// goodFeaturesToTrack: minimum distance [default: 7].
    #[arg(long, allow_negative_numbers = true)]
    min_distance: Option<f64>,
    /// Search window N or W,H (odd sides ≥ 3).
    #[arg(long, default_value = "21", value_parser = parse_usize_pair)]
    win_size: (usize, usize),
    /// Highest pyramid level (0 = no pyramid).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    max_level: i32,
    /// Maximum iterations per level (OpenCV clamps to 0..=100).
    #[arg(long, default_value_t = 30)]
    criteria_count: u32,
    /// Stop when the step is below this (px).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    criteria_eps: f64,
    /// Drop points whose normalised minimum eigenvalue is below this.
    #[arg(long, default_value_t = 1e-4, allow_negative_numbers = true)]
    min_eig_threshold: f64,
    /// OPTFLOW_USE_INITIAL_FLOW: start from the guesses in this JSON file ({"next": [[x, y], ...]} or
    /// {"corners": [...]}), one per point.
    #[arg(long)]
    use_initial_flow: Option<PathBuf>,
    /// OPTFLOW_LK_GET_MIN_EIGENVALS: report the minimum eigenvalue as err.
    #[arg(long)]
    get_min_eigenvals: bool,
    /// Draw the tracks as arrows over NEXT into this RGB .png (green: tracked, red: lost).
    #[arg(long)]
    draw: Option<PathBuf>,
}

/// Reads `[[x, y], ...]` under `key` (the first of `keys` present) from a JSON file.
fn read_points(path: &Path, keys: &[&str]) -> Result<Vec<glam::Vec2>, CliError> {
    let bad = |why: String| CliError::Runtime(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let list = keys
        .iter()
        .find_map(|k| v.get(*k))
        .and_then(|l| l.as_array())
        .ok_or_else(|| bad(format!("expected an object with a list {:?}", keys.join("\" or \""))))?;
    list.iter()
        .enumerate()
        .map(|(i, p)| match p.as_array().map(|a| a.as_slice()) {
            Some([x, y]) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => Ok(glam::Vec2::new(x as f32, y as f32)),
                _ => Err(bad(format!("point {i} is not two numbers"))),
            },
            _ => Err(bad(format!("point {i} is not [x, y]"))),
        })
        .collect()
}

fn xy(pts: &[glam::Vec2]) -> Vec<serde_json::Value> {
    pts.iter().map(|p| serde_json::json!([p.x, p.y])).collect()
}

/// `peregrine track`: `cv2.calcOpticalFlowPyrLK(prev, next, pts, None, winSize, maxLevel, criteria, flags,
/// minEigThreshold)`.
pub fn track(a: &TrackArgs) -> Result<(), CliError> {
    if let Some(d) = &a.draw {
        check_png("--draw", d)?;
    }
    let prev = io::load_gray_u8(&a.prev)?;
    let next = io::load_gray_u8(&a.next)?;
    let pts = match &a.points {
        Some(p) => read_points(p, &["corners"])?,
        None => {
            let d = GfttParams { max_corners: 500, quality_level: 0.01, min_distance: 7.0, ..GfttParams::default() };
            let gp = GfttParams {
                max_corners: a.max_corners.unwrap_or(d.max_corners),
                quality_level: a.quality_level.unwrap_or(d.quality_level),
                min_distance: a.min_distance.unwrap_or(d.min_distance),
                ..d
            };
            peregrine::kernels::features::good_features_to_track(prev.view(), None, &gp)?
                .iter()
                .map(|c| glam::Vec2::new(c.x, c.y))
                .collect()
        }
    };
    let guess = a.use_initial_flow.as_ref().map(|p| read_points(p, &["next", "corners"])).transpose()?;
    let params = LkParams {
        win_size: a.win_size,
        max_level: a.max_level,
        criteria: TermCriteria::new(a.criteria_count, a.criteria_eps),
        use_initial_flow: guess.is_some(),
        get_min_eigenvals: a.get_min_eigenvals,
        min_eig_threshold: a.min_eig_threshold,
    };
    let out = calc_optical_flow_pyr_lk(prev.view(), next.view(), &pts, guess.as_deref(), &params)?;
    let status: Vec<u8> = out.status.iter().map(|&s| u8::from(s)).collect();
    println!("{}", serde_json::json!({"prev": xy(&pts), "next": xy(&out.next_pts), "status": status, "err": out.err}));
    if let Some(d) = &a.draw {
        let mut canvas = Canvas::from_gray(&next);
        for ((p, q), &s) in pts.iter().zip(&out.next_pts).zip(&out.status) {
            if s {
                canvas.arrow(p.x, p.y, q.x, q.y, [32, 220, 32]);
            } else {
                canvas.cross(p.x, p.y, 2, [255, 32, 32]);
            }
        }
        canvas.save_png(d)?;
    }
    Ok(())
}

/// `peregrine pyr-down` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine pyr-down photo.png --out half.png")]
pub struct PyrDownArgs {
    #[command(flatten)]
    io: IoArgs,
}

/// `peregrine pyr-down`: `cv2.pyrDown` (default size, reflect-101) on u8 or f32.
pub fn pyr_down(a: &PyrDownArgs) -> Result<(), CliError> {
    let out = match a.io.load()? {
        AnyImage::U8(i) => AnyImage::U8(pyramid::pyr_down(i.view())?),
        AnyImage::F32(i) => AnyImage::F32(pyramid::pyr_down(i.view())?),
        other => {
            return Err(CliError::Runtime(format!("pyrDown: u8 or f32 input expected, got {:?}", other.depth())));
        }
    };
    a.io.emit(&out)
}
