//! `peregrine pnp`: camera pose from 3-D ↔ 2-D correspondences (cv2.solvePnP / cv2.solvePnPRansac, ITERATIVE).
//!
//! ```text
//! object = OBJ.npy (N×3, f32 or f64);  image = IMG.npy (N×2);  camera = CAMERA.json {"fx","fy","cx","cy"[,"dist"]}
//! dist   = --dist k1,k2,p1,p2[,k3[,k4,k5,k6]]  (overrides the JSON's "dist"; neither = no distortion)
//! pose   = --ransac ? solve_pnp_ransac(…, {iterations, reprojection_error, 0.99}) : solve_pnp(…)
//! print {"rvec": [...], "tvec": [...], "rms": .., "inliers": [...]}    (inliers = all indices without --ransac)
//! ```
//! Shapes, lengths, finiteness, the point count, degenerate geometry and a singular camera are checked by the
//! library; its error is printed on one line (exit 1).

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};
use peregrine::kernels::geometry::{Camera, Distortion, PnpParams, RansacParams, solve_pnp, solve_pnp_ransac};
use peregrine::kernels::io;
use serde_json::{Value, json};

use super::CliError;
use super::args::parse_list;

/// `peregrine pnp` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "OUTPUT: one JSON object on stdout,\n  \
{\"rvec\": [rx, ry, rz], \"tvec\": [tx, ty, tz], \"rms\": px, \"inliers\": [i, ...]}\n\n\
EXAMPLES:\n  peregrine pnp --object obj.npy --image img.npy --camera cam.json\n  \
peregrine pnp --object obj.npy --image img.npy --camera cam.json --dist -0.2,0.05,0,0 --ransac --reprojection-error 4")]
pub struct PnpArgs {
    /// Object points, N×3 .npy (f32 or f64).
    #[arg(long)]
    object: PathBuf,
    /// Image points in pixels, N×2 .npy (f32 or f64).
    #[arg(long)]
    image: PathBuf,
    /// Camera intrinsics, JSON {"fx": .., "fy": .., "cx": .., "cy": ..} with an optional "dist": [k1, k2, ...].
    #[arg(long)]
    camera: PathBuf,
    /// Distortion coefficients k1,k2,p1,p2[,k3[,k4,k5,k6]] (overrides the camera file's "dist").
    #[arg(long, allow_negative_numbers = true)]
    dist: Option<String>,
    /// Robust estimate with RANSAC (EPnP samples of 5 points, then LM on the inliers).
    #[arg(long)]
    ransac: bool,
    /// RANSAC inlier threshold in pixels.
    #[arg(long, default_value_t = 8.0, allow_negative_numbers = true)]
    reprojection_error: f64,
    /// RANSAC iterations (upper bound; the count adapts to the inlier ratio at confidence 0.99).
    #[arg(long, default_value_t = 100)]
    iterations: usize,
}

fn parse_dist(s: &str) -> Result<Vec<f64>, String> {
    parse_list(s, |x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
}

fn points(path: &Path, cols: usize) -> Result<Vec<f64>, CliError> {
    let a = io::read_npy_array(path)?;
    let ok = match a.shape.as_slice() {
        [_, c] => *c == cols,
        [_, 1, c] => *c == cols,
        _ => false,
    };
    if !ok {
        return Err(CliError::Runtime(format!("{}: shape {:?} is not N×{cols}", path.display(), a.shape)));
    }
    Ok(a.data)
}

fn camera(path: &Path) -> Result<(Camera, Option<Vec<f64>>), CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError::Runtime(format!("{}: {e}", path.display())))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| CliError::Runtime(format!("{}: {e}", path.display())))?;
    let num = |k: &str| {
        v.get(k)
            .and_then(Value::as_f64)
            .ok_or_else(|| CliError::Runtime(format!("{}: \"{k}\" is missing or not a number", path.display())))
    };
    let cam = Camera { fx: num("fx")?, fy: num("fy")?, cx: num("cx")?, cy: num("cy")? };
    let dist = match v.get("dist") {
        None | Some(Value::Null) => None,
        Some(Value::Array(a)) => Some(
            a.iter()
                .map(|x| {
                    x.as_f64()
                        .ok_or_else(|| CliError::Runtime(format!("{}: \"dist\" holds a non-number", path.display())))
                })
                .collect::<Result<Vec<f64>, CliError>>()?,
        ),
        Some(_) => return Err(CliError::Runtime(format!("{}: \"dist\" is not a list", path.display()))),
    };
    Ok((cam, dist))
}

/// Runs `peregrine pnp`.
pub fn run(a: &PnpArgs) -> Result<(), CliError> {
    let obj: Vec<DVec3> = points(&a.object, 3)?.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect();
    let img: Vec<DVec2> = points(&a.image, 2)?.chunks_exact(2).map(|p| DVec2::new(p[0], p[1])).collect();
    let (cam, file_dist) = camera(&a.camera)?;
    let cli_dist =
        a.dist.as_deref().map(parse_dist).transpose().map_err(|e| CliError::Usage(format!("--dist: {e}")))?;
    let dist = Distortion::from_slice(cli_dist.as_deref().or(file_dist.as_deref()).unwrap_or(&[]))?;
    let (sol, inliers) = if a.ransac {
        let p =
            RansacParams { iterations: a.iterations, reprojection_error: a.reprojection_error, ..Default::default() };
        let r = solve_pnp_ransac(&obj, &img, &cam, &dist, &p)?;
        (r.solution, r.inliers)
    } else {
        (solve_pnp(&obj, &img, &cam, &dist, &PnpParams::default())?, (0..obj.len()).collect())
    };
    let out = json!({"rvec": sol.pose.rvec, "tvec": sol.pose.tvec, "rms": sol.rms, "inliers": inliers});
    println!("{out}");
    Ok(())
}
