//! Sequence folders: what `peregrine sim tof` writes and `peregrine tof map|locate` read.
//!
//! ```text
//! DIR/camera.json        {"camera": TofCamera, "mounting": Mounting, "seed": S, "frames": N}
//! DIR/scene.json         the Scene
//! DIR/groundtruth.txt    TUM, one robot pose a frame (tz = 0; the camera sits on it as `mounting` says)
//! DIR/frames/NNNNNN_xyz.npy   H × W × 3 f32, camera coordinates (x right, y up, z forward), invalid = (0, 0, 0)
//! DIR/frames/NNNNNN_amp.npy   H × W f32 amplitude
//! ```

use super::camera::{Mounting, TofCamera, TofFrame};
use super::scene::Scene;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use peregrine_kernels::io::{read_npy_array, write_npy_array};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Everything the simulator needs for one sequence.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The scene.
    pub scene: Scene,
    /// The camera.
    pub camera: TofCamera,
    /// The camera's mounting on the robot.
    pub mounting: Mounting,
    /// Robot poses, one a frame.
    pub trajectory: Trajectory,
    /// Noise seed.
    pub seed: u64,
}

/// The contents of `camera.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraFile {
    /// Camera model.
    pub camera: TofCamera,
    /// Mounting.
    pub mounting: Mounting,
    /// Seed used.
    pub seed: u64,
    /// Number of frames.
    pub frames: usize,
}

/// Renders every frame of `cfg` in memory (no files): the in-process path of the evaluation.
pub fn simulate_frames(cfg: &SimConfig) -> Result<Vec<TofFrame>> {
    cfg.scene.validate(Path::new("<scene>"))?;
    cfg.trajectory
        .poses
        .iter()
        .enumerate()
        .map(|(i, &p)| cfg.camera.render(&cfg.scene, &cfg.mounting, p, cfg.seed, i as u64))
        .collect()
}

fn frame_paths(dir: &Path, i: usize) -> (PathBuf, PathBuf) {
    let f = dir.join("frames");
    (f.join(format!("{i:06}_xyz.npy")), f.join(format!("{i:06}_amp.npy")))
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(Error::io(path))
}

/// Simulates `cfg` into the folder `dir` (created if missing): the library side of `peregrine sim tof`.
/// `progress(i)` is called after each frame.
pub fn write_sequence(dir: impl AsRef<Path>, cfg: &SimConfig, mut progress: impl FnMut(usize)) -> Result<CameraFile> {
    let dir = dir.as_ref();
    cfg.scene.validate(Path::new("<scene>"))?;
    cfg.camera.validate()?;
    std::fs::create_dir_all(dir.join("frames")).map_err(Error::io(dir))?;
    let info =
        CameraFile { camera: cfg.camera, mounting: cfg.mounting, seed: cfg.seed, frames: cfg.trajectory.poses.len() };
    let json = serde_json::to_string_pretty(&info).unwrap_or_default();
    write_text(&dir.join("camera.json"), &json)?;
    write_text(&dir.join("scene.json"), &cfg.scene.to_json())?;
    write_text(&dir.join("groundtruth.txt"), &cfg.trajectory.to_tum())?;
    let (w, h) = (cfg.camera.width as u64, cfg.camera.height as u64);
    for (i, &p) in cfg.trajectory.poses.iter().enumerate() {
        let f = cfg.camera.render(&cfg.scene, &cfg.mounting, p, cfg.seed, i as u64)?;
        let (xp, ap) = frame_paths(dir, i);
        write_npy_array(&xp, &[h, w, 3], &f.xyz)?;
        write_npy_array(&ap, &[h, w], &f.amplitude)?;
        progress(i);
    }
    Ok(info)
}

/// A sequence folder opened for reading.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder.
    pub dir: PathBuf,
    /// `camera.json`.
    pub info: CameraFile,
    /// `groundtruth.txt`, when present.
    pub ground_truth: Option<Trajectory>,
}

impl Sequence {
    /// Opens `dir`: reads `camera.json` and, if present, `groundtruth.txt`.
    pub fn open(dir: impl AsRef<Path>) -> Result<Sequence> {
        let dir = dir.as_ref().to_path_buf();
        let cp = dir.join("camera.json");
        let text = std::fs::read_to_string(&cp).map_err(Error::io(&cp))?;
        let info: CameraFile = serde_json::from_str(&text)
            .map_err(|e| Error::Sequence { path: cp.clone(), reason: format!("does not parse: {e}") })?;
        info.camera.validate()?;
        let gp = dir.join("groundtruth.txt");
        let ground_truth = if gp.exists() { Some(Trajectory::load_tum(&gp)?) } else { None };
        if let Some(gt) = &ground_truth
            && gt.poses.len() != info.frames
        {
            return Err(Error::Sequence {
                path: gp,
                reason: format!("{} poses for {} frames", gt.poses.len(), info.frames),
            });
        }
        Ok(Sequence { dir, info, ground_truth })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.info.frames
    }

    /// True when the sequence has no frame.
    pub fn is_empty(&self) -> bool {
        self.info.frames == 0
    }

    /// Reads frame `i` (XYZ, and amplitude when its file exists), checking the shape against the camera.
    pub fn frame(&self, i: usize) -> Result<TofFrame> {
        let (xp, ap) = frame_paths(&self.dir, i);
        let mut f = read_xyz_npy(&xp, self.info.camera.width, self.info.camera.height)?;
        if ap.exists() {
            let a = read_npy_array(&ap)?;
            if a.shape != [f.height, f.width] {
                return Err(Error::FrameShape {
                    what: ap.display().to_string(),
                    got: a.shape,
                    expected: vec![f.height, f.width],
                });
            }
            f.amplitude = a.data.iter().map(|&v| v as f32).collect();
        }
        Ok(f)
    }
}

/// Reads an `H × W × 3` XYZ `.npy` and checks it is `height × width × 3`.
pub fn read_xyz_npy(path: &Path, width: usize, height: usize) -> Result<TofFrame> {
    let a = read_npy_array(path)?;
    if a.shape != [height, width, 3] {
        return Err(Error::FrameShape {
            what: path.display().to_string(),
            got: a.shape,
            expected: vec![height, width, 3],
        });
    }
    Ok(TofFrame {
        width,
        height,
        xyz: a.data.iter().map(|&v| v as f32).collect(),
        amplitude: vec![0.0; width * height],
    })
}
