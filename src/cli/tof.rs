//! `peregrine sim tof`, `peregrine tof map` and `peregrine tof locate`: the time-of-flight localizer of issue 7
//! from the command line (library: `peregrine::localize::{sim, tof}`).
//!
//! ```text
//! sim tof:    scene = --scene FILE | laboratory;  path = loop | line | TUM FILE (first --frames poses)
//!             camera = SR4000 with range noise --noise;  write_sequence(--out DIR, seed --seed)
//! tof map:    seq = Sequence::open(DIR) (needs groundtruth.txt);  map = map_sequence(seq, defaults)
//!             refuse an empty map;  mapfile::save(--out MAP) (atomic)
//! tof locate: (map, params) = mapfile::load(MAP);  params.variant = --variant, mounting = seq's camera.json
//!             results = locate_sequence (progress bar on stderr, hidden when stderr is not a terminal)
//!             write the estimated trajectory (localized frames) as TUM to --out
//!             print JSON: counts (frames, localized, why not, non-finite pixels) and, with ground truth,
//!             the metrics (position / yaw error median and p95, identification precision, ms a frame)
//!             --plot: top view (room, objects, true and estimated paths, identified corners), see tof_plot
//! ```
//! Every failure is one `error: …` line (exit 1); a frame that cannot be localized is counted, not an error.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use peregrine::localize::sim::{Mounting, Scene, SimConfig, TofCamera, Trajectory, write_sequence};
use peregrine::localize::tof::{
    self, FrameResult, Localizer, NotLocalized, TofParams, Variant, eval, locate_sequence, map_sequence, mapfile,
};
use peregrine::localize::{self as loc_crate, sim::Sequence};

use super::CliError;
use super::tof_plot::draw_top_view;

impl From<loc_crate::Error> for CliError {
    fn from(e: loc_crate::Error) -> Self {
        CliError::Runtime(e.to_string())
    }
}

/// `peregrine sim <SIMULATOR>`.
#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Simulate an SR4000-like time-of-flight camera along a robot path into a sequence folder.
    Tof(SimTofArgs),
}

/// `peregrine sim tof` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLES:\n  peregrine sim tof --trajectory loop --frames 240 --out seq-map\n  \
peregrine sim tof --trajectory line --frames 60 --noise 0.02 --seed 7 --out seq-line\n\n\
Writes DIR/frames/NNNNNN_xyz.npy (H×W×3 f32, camera x right, y up, z forward), NNNNNN_amp.npy,\n\
groundtruth.txt (TUM), scene.json and camera.json.")]
pub struct SimTofArgs {
    /// Scene JSON (boxes, oriented boxes, cylinders, planes); default: the built-in laboratory.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Robot path: `loop` (ellipse 2.0 × 1.2 m around the room's centre), `line`, or a TUM file.
    #[arg(long, default_value = "loop")]
    pub trajectory: String,
    /// Frames (for a TUM file: its first N poses) [default: 120, or the whole file].
    #[arg(long)]
    pub frames: Option<usize>,
    /// Range noise σ, metres.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub noise: f64,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// `peregrine tof <STEP>`.
#[derive(Debug, clap::Subcommand)]
pub enum TofCommand {
    /// Build a map from a sequence folder with its ground-truth poses.
    Map(TofMapArgs),
    /// Localize every frame of a sequence folder against a map.
    Locate(TofLocateArgs),
}

/// `peregrine tof map` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine tof map seq-map --out lab.map\n\n\
Prints {\"frames\", \"landmarks\", \"relations\": {\"faithful\", \"invariant\"}, \"skipped_frames\"} as JSON.")]
pub struct TofMapArgs {
    /// Sequence folder (from `peregrine sim tof`), with groundtruth.txt.
    pub dir: PathBuf,
    /// Map file to write (atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// `peregrine tof locate` arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "EXAMPLE:\n  peregrine tof locate seq-line --map lab.map --variant invariant --out est.tum --plot top.png\n\n\
Prints one JSON object: frame counts, why frames were not localized, non-finite pixels skipped, and, when the\n\
folder has groundtruth.txt, \"metrics\" (position error median/p95 in metres, yaw error in degrees, share of\n\
frames localized, identification precision, milliseconds a frame)."
)]
pub struct TofLocateArgs {
    /// Sequence folder.
    pub dir: PathBuf,
    /// Map file (from `peregrine tof map`).
    #[arg(long)]
    pub map: PathBuf,
    /// Relation variant: `faithful` (the paper's N, Sy, Sz; Chebyshev + median) or `invariant` (N, Δh, h̄).
    #[arg(long, default_value = "invariant")]
    pub variant: String,
    /// Estimated trajectory, TUM format (localized frames only).
    #[arg(long)]
    pub out: PathBuf,
    /// Top-view plot (PNG) of the room, the true and estimated paths and the identified corners.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

fn trajectory(spec: &str, frames: Option<usize>) -> Result<Trajectory, CliError> {
    let n = frames.unwrap_or(120);
    if frames == Some(0) {
        return Err(CliError::Usage("--frames must be at least 1".into()));
    }
    Ok(match spec {
        "loop" => Trajectory::lab_loop(n)?,
        "line" => Trajectory::lab_line(n)?,
        file => {
            let mut t = Trajectory::load_tum(file)?;
            if t.poses.is_empty() {
                return Err(CliError::Runtime(format!("trajectory {file}: no poses")));
            }
            if let Some(n) = frames {
                t.poses.truncate(n);
                t.times.truncate(n);
            }
            t
        }
    })
}

fn progress_bar(len: usize, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len as u64);
    if let Ok(style) = ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} [{elapsed_precise}]") {
        pb.set_style(style);
    }
    pb.set_message(what.to_string());
    pb
}

/// `peregrine sim tof`.
pub fn sim_tof(a: &SimTofArgs) -> Result<(), CliError> {
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        return Err(CliError::Usage(format!("--noise {} must be a finite σ >= 0 (metres)", a.noise)));
    }
    let scene = match &a.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::laboratory(),
    };
    let traj = trajectory(&a.trajectory, a.frames)?;
    let mut camera = TofCamera::default();
    camera.noise.sigma = a.noise;
    let cfg = SimConfig { scene, camera, mounting: Mounting::default(), trajectory: traj, seed: a.seed };
    let pb = progress_bar(cfg.trajectory.poses.len(), "simulating");
    let info = write_sequence(&a.out, &cfg, |_| pb.inc(1))?;
    pb.finish_and_clear();
    println!(
        "{}",
        serde_json::json!({"out": a.out.display().to_string(), "frames": info.frames, "seed": info.seed,
            "noise": a.noise, "width": camera.width, "height": camera.height})
    );
    Ok(())
}

/// Builds a map from a sequence and refuses an empty one (the CLI side of `peregrine tof map`).
pub fn map_dir(dir: &Path) -> Result<(tof::TofMap, TofParams, Sequence), CliError> {
    let seq = Sequence::open(dir)?;
    let params = TofParams { mounting: seq.info.mounting, ..TofParams::default() };
    let map = map_sequence(&seq, &params)?;
    if map.relations.is_empty() {
        return Err(CliError::Runtime(format!(
            "{}: the map would be empty: no usable corners in {} frames (all-invalid depth or flat scenes)",
            dir.display(),
            seq.len()
        )));
    }
    Ok((map, params, seq))
}

/// `peregrine tof map`.
pub fn tof_map(a: &TofMapArgs) -> Result<(), CliError> {
    let (map, params, seq) = map_dir(&a.dir)?;
    mapfile::save(&a.out, &map, &params)?;
    println!(
        "{}",
        serde_json::json!({"frames": seq.len(), "landmarks": map.landmarks.len(),
            "relations": {"faithful": map.count(Variant::Faithful), "invariant": map.count(Variant::Invariant)},
            "out": a.out.display().to_string()})
    );
    Ok(())
}

/// The counts and (with ground truth) metrics of a localization run, as printed by `peregrine tof locate`.
pub fn locate_json(
    variant: Variant,
    results: &[FrameResult],
    truth: Option<&[peregrine::localize::sim::Pose2]>,
    map: &tof::TofMap,
    ms: &[f64],
) -> serde_json::Value {
    let (mut invalid, mut few_corners, mut few_ids) = (0usize, 0usize, 0usize);
    for r in results {
        match r.pose {
            Err(NotLocalized::AllInvalidDepth) => invalid += 1,
            Err(NotLocalized::FewCorners { .. }) => few_corners += 1,
            Err(NotLocalized::FewIdentifications { .. }) => few_ids += 1,
            Ok(_) => {}
        }
    }
    let nonfinite: usize = results.iter().map(|r| r.stats.nonfinite_pixels).sum();
    let localized = results.iter().filter(|r| r.pose.is_ok()).count();
    let mut v = serde_json::json!({
        "variant": variant,
        "frames": results.len(),
        "localized": localized,
        "not_localized": {"all_invalid_depth": invalid, "few_corners": few_corners,
            "few_identifications": few_ids},
        "nonfinite_pixels_skipped": nonfinite,
        "ms_per_frame": ms.iter().sum::<f64>() / ms.len().max(1) as f64,
    });
    if let Some(t) = truth {
        v["metrics"] = serde_json::to_value(eval::metrics(results, t, map, ms)).unwrap_or_default();
    }
    v
}

/// `peregrine tof locate`.
pub fn tof_locate(a: &TofLocateArgs) -> Result<(), CliError> {
    let variant: Variant = a.variant.parse().map_err(|e: loc_crate::Error| CliError::Usage(e.to_string()))?;
    if let Some(p) = &a.plot {
        super::output::check_png("--plot", p)?;
    }
    let seq = Sequence::open(&a.dir)?;
    let (map, params) = mapfile::load(&a.map)?;
    let loc = Localizer::new(map, TofParams { variant, mounting: seq.info.mounting, ..params })?;
    let pb = progress_bar(seq.len(), "localizing");
    let res = locate_sequence(&loc, &seq, |_| pb.inc(1));
    pb.finish_and_clear();
    let (results, traj, ms) = res?;
    std::fs::write(&a.out, traj.to_tum()).map_err(|e| CliError::Runtime(format!("{}: {e}", a.out.display())))?;
    let truth = seq.ground_truth.as_ref().map(|g| g.poses.as_slice());
    println!("{}", locate_json(variant, &results, truth, &loc.map, &ms));
    if let Some(p) = &a.plot {
        let scene = Scene::load(seq.dir.join("scene.json"))?;
        let view = eval::top_view(&scene, truth.unwrap_or(&[]), &results, &loc.map);
        draw_top_view(&view, p)?;
    }
    Ok(())
}

/// The ToF part of `peregrine demo`: simulate a mapping run (two loops of the laboratory, one each way, 90
/// frames each) and a test run (a shifted loop, 40 frames, another seed), map, localize with the invariant
/// variant, return the metrics as JSON and write `tof_top_view.png` into `out`.
pub fn demo_tof(out: &Path) -> Result<serde_json::Value, CliError> {
    use peregrine::localize::sim::simulate_frames;
    let mapping = Trajectory::concat(&[
        Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, true, 0.0)?,
        Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, false, 0.0)?,
    ]);
    let test = Trajectory::ellipse([4.0, 3.0], [1.9, 1.1], 40, true, 0.37)?;
    let base = SimConfig {
        scene: Scene::laboratory(),
        camera: TofCamera::default(),
        mounting: Mounting::default(),
        trajectory: mapping,
        seed: 1000,
    };
    let params = TofParams { variant: Variant::Invariant, mounting: base.mounting, ..TofParams::default() };
    let frames = simulate_frames(&base)?;
    let (map, _) = tof::build_map(frames.into_iter().zip(base.trajectory.poses.iter().copied()).map(Ok), &params)?;
    let loc = Localizer::new(map, params)?;
    let frames = simulate_frames(&SimConfig { trajectory: test.clone(), seed: 1, ..base.clone() })?;
    let mut results = Vec::with_capacity(frames.len());
    let mut ms = Vec::with_capacity(frames.len());
    for f in &frames {
        let t0 = std::time::Instant::now();
        results.push(loc.locate(f)?);
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let view = eval::top_view(&base.scene, &test.poses, &results, &loc.map);
    draw_top_view(&view, &out.join("tof_top_view.png"))?;
    Ok(locate_json(Variant::Invariant, &results, Some(&test.poses), &loc.map, &ms))
}
