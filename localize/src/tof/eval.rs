//! Evaluation on the simulator: a mapping run with true poses, then localization runs on other paths and seeds.
//!
//! ```text
//! map  = build_map(render(lab, mapping path, seed_map), true poses)
//! for each test path, each seed: render, locate every frame (1 thread, timed)
//!     position error = |t̂ − t|, yaw error = |wrap(θ̂ − θ)|  over localized frames (median, p95)
//!     localized share = localized frames / frames
//!     identification correct ⇔ both observed corners, put in the world by the TRUE pose, lie within
//!                               `correct_radius` (5 cm) of the map landmarks they were matched to
//!     ms per frame = wall time of Localizer::locate (corners + relations + identification + pose)
//! map growth: the map plus (f − 1)·|map| decoy relations whose components are drawn independently from the
//!             map's own relations (same marginals, no joint structure) between random landmarks
//! ```

use super::corners::{CornerDetector, harris_corners};
use super::locate::{FrameResult, Localizer, build_map_with};
use super::map::{StoredRelation, TofMap};
use super::params::{TofParams, Variant};
use crate::error::Result;
use crate::sim::{
    Mounting, Object, Pose2, Rng, Room, Scene, SimConfig, TofCamera, Trajectory, simulate_frames, wrap_angle,
};
use glam::{DVec2, DVec3};
use std::time::Instant;

/// Metrics of one localization run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RunMetrics {
    /// Frames in the run.
    pub frames: usize,
    /// Frames localized.
    pub localized: usize,
    /// localized / frames.
    pub localized_share: f64,
    /// Median position error, metres.
    pub pos_median: f64,
    /// 95th percentile position error, metres.
    pub pos_p95: f64,
    /// Median yaw error, degrees.
    pub yaw_median_deg: f64,
    /// 95th percentile yaw error, degrees.
    pub yaw_p95_deg: f64,
    /// Identifications made.
    pub identifications: usize,
    /// Share of identifications that were correct.
    pub precision: f64,
    /// Mean milliseconds per frame.
    pub ms_mean: f64,
    /// 95th percentile milliseconds per frame.
    pub ms_p95: f64,
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// Whether an identification is correct (module doc), given the frame's true pose.
#[must_use]
pub fn identification_correct(
    res: &FrameResult,
    id: &super::Identification,
    truth: Pose2,
    map: &TofMap,
    radius: f64,
) -> bool {
    let world = |c: &super::ObservedCorner| {
        let w = truth.apply(DVec2::new(c.robot.x, c.robot.y));
        DVec3::new(w.x, w.y, c.robot.z)
    };
    let (a, b) = (world(&res.corners[id.observed.0]), world(&res.corners[id.observed.1]));
    let (la, lb) = (map.landmarks[id.landmarks.0 as usize].pos, map.landmarks[id.landmarks.1 as usize].pos);
    (a - la).length() < radius && (b - lb).length() < radius
}

/// Metrics of a run from its per-frame results, true poses, and per-frame times (ms).
#[must_use]
pub fn metrics(results: &[FrameResult], truth: &[Pose2], map: &TofMap, ms: &[f64]) -> RunMetrics {
    let (mut pos, mut yaw) = (Vec::new(), Vec::new());
    let (mut ids, mut correct) = (0usize, 0usize);
    for (r, &t) in results.iter().zip(truth) {
        if let Ok(p) = r.pose {
            pos.push(((p.x - t.x).powi(2) + (p.y - t.y).powi(2)).sqrt());
            yaw.push(wrap_angle(p.theta - t.theta).abs().to_degrees());
        }
        for id in &r.identifications {
            ids += 1;
            correct += usize::from(identification_correct(r, id, t, map, 0.05));
        }
    }
    let mut ms = ms.to_vec();
    RunMetrics {
        frames: results.len(),
        localized: pos.len(),
        localized_share: pos.len() as f64 / results.len().max(1) as f64,
        pos_median: percentile(&mut pos, 0.5),
        pos_p95: percentile(&mut pos, 0.95),
        yaw_median_deg: percentile(&mut yaw, 0.5),
        yaw_p95_deg: percentile(&mut yaw, 0.95),
        identifications: ids,
        precision: correct as f64 / ids.max(1) as f64,
        ms_mean: ms.iter().sum::<f64>() / ms.len().max(1) as f64,
        ms_p95: percentile(&mut ms, 0.95),
    }
}

/// Adds decoy relations until the map holds `factor` times its relations (module doc); deterministic for `seed`.
#[must_use]
pub fn grow_map(map: &TofMap, factor: usize, seed: u64) -> TofMap {
    let mut rels = map.relations.clone();
    let n = map.relations.len();
    let nl = map.landmarks.len() as u64;
    if n == 0 || nl < 2 {
        return map.clone();
    }
    let mut rng = Rng::new(seed);
    let pick = |rng: &mut Rng| map.relations[(rng.next_u64() % n as u64) as usize];
    for _ in 0..n * factor.saturating_sub(1) {
        let base = pick(&mut rng);
        let desc = [base.desc[0], pick(&mut rng).desc[1], pick(&mut rng).desc[2]];
        let a = (rng.next_u64() % nl) as u32;
        let b = ((u64::from(a) + 1 + rng.next_u64() % (nl - 1)) % nl) as u32;
        rels.push(StoredRelation { variant: base.variant, level: base.level, a, b, desc });
    }
    TofMap::for_lookup(map.landmarks.clone(), rels)
}

/// One evaluation set-up on the simulator.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Scene (default: the laboratory).
    pub scene: Scene,
    /// Camera, with its noise.
    pub camera: TofCamera,
    /// Localizer parameters (mounting included; the variant is set per run).
    pub params: TofParams,
    /// Mapping path.
    pub mapping: Trajectory,
    /// Seed of the mapping run.
    pub map_seed: u64,
    /// Test paths with their names.
    pub tests: Vec<(String, Trajectory)>,
    /// Noise seeds of the test runs.
    pub test_seeds: Vec<u64>,
    /// Corner detector (default [`harris_corners`]).
    pub detector: CornerDetector,
}

impl EvalConfig {
    /// The default: laboratory, SR4000 with range noise `sigma`, mapping on four loops (two each way, 480 frames),
    /// tests on a shifted loop (120 frames), a clockwise loop (120) and a line (60), two seeds.
    pub fn lab(sigma: f64) -> Result<EvalConfig> {
        let mapping = Trajectory::concat(&[
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 120, true, 0.0)?,
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 120, false, 0.0)?,
            Trajectory::ellipse([4.0, 3.0], [1.8, 1.0], 120, true, 0.1)?,
            Trajectory::ellipse([4.0, 3.0], [2.2, 1.4], 120, false, 0.1)?,
        ]);
        let tests = vec![
            ("loop+10cm".to_string(), Trajectory::ellipse([4.0, 3.0], [1.9, 1.1], 120, true, 0.37)?),
            ("loop-cw".to_string(), Trajectory::ellipse([4.05, 2.95], [2.1, 1.3], 120, false, 1.1)?),
            ("line".to_string(), Trajectory::line([1.6, 2.1], [6.4, 2.1], 60)?),
        ];
        let mut camera = TofCamera::default();
        camera.noise.sigma = sigma;
        Ok(EvalConfig {
            scene: Scene::laboratory(),
            camera,
            params: TofParams::default(),
            mapping,
            map_seed: 1000,
            tests,
            test_seeds: vec![1, 2],
            detector: harris_corners,
        })
    }
}

/// One row of an evaluation: a test path, seed and variant.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EvalRow {
    /// Test path name.
    pub path: String,
    /// Noise seed.
    pub seed: u64,
    /// Variant.
    pub variant: Variant,
    /// Metrics.
    pub metrics: RunMetrics,
}

fn sim(cfg: &EvalConfig, traj: &Trajectory, seed: u64, mounting: Mounting) -> Result<Vec<crate::sim::TofFrame>> {
    simulate_frames(&SimConfig {
        scene: cfg.scene.clone(),
        camera: cfg.camera,
        mounting,
        trajectory: traj.clone(),
        seed,
    })
}

/// Builds the map of `cfg`'s mapping run.
pub fn eval_map(cfg: &EvalConfig) -> Result<TofMap> {
    let frames = sim(cfg, &cfg.mapping, cfg.map_seed, cfg.params.mounting)?;
    Ok(build_map_with(frames.into_iter().zip(cfg.mapping.poses.iter().copied()).map(Ok), &cfg.params, cfg.detector)?.0)
}

/// Runs every test path and seed with each of `variants` against `map` (time measured at 1 thread).
pub fn evaluate(cfg: &EvalConfig, map: &TofMap, variants: &[Variant]) -> Result<Vec<EvalRow>> {
    let mut rows = Vec::new();
    for (name, traj) in &cfg.tests {
        for &seed in &cfg.test_seeds {
            let frames = sim(cfg, traj, seed, cfg.params.mounting)?;
            for &variant in variants {
                let mut loc = Localizer::new(map.clone(), TofParams { variant, ..cfg.params })?;
                loc.detector = cfg.detector;
                let (results, ms) = peregrine_kernels::par::with_threads(1, || -> Result<_> {
                    let mut results = Vec::with_capacity(frames.len());
                    let mut ms = Vec::with_capacity(frames.len());
                    let mut prior = None;
                    for f in &frames {
                        let t0 = Instant::now();
                        let r = loc.locate_with_prior(f, prior)?;
                        prior = r.pose.ok();
                        ms.push(t0.elapsed().as_secs_f64() * 1e3);
                        results.push(r);
                    }
                    Ok((results, ms))
                })?;
                let m = metrics(&results, &traj.poses, map, &ms);
                rows.push(EvalRow { path: name.clone(), seed, variant, metrics: m });
            }
        }
    }
    Ok(rows)
}

/// What the top-view plot shows; the CLI draws it.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct TopView {
    /// Room outline.
    pub room: Option<[[f64; 2]; 2]>,
    /// Footprints of the scene's bounded objects (closed polygons, XY).
    pub footprints: Vec<Vec<[f64; 2]>>,
    /// True path (XY).
    pub truth: Vec<[f64; 2]>,
    /// Estimated path (XY), localized frames only.
    pub estimate: Vec<[f64; 2]>,
    /// Map landmarks used by kept identifications (XYZ), deduplicated.
    pub identified: Vec<[f64; 3]>,
}

/// The top view of a localization run.
#[must_use]
pub fn top_view(scene: &Scene, truth: &[Pose2], results: &[FrameResult], map: &TofMap) -> TopView {
    let Room { min, max } = scene.outline();
    let mut footprints = Vec::new();
    for o in &scene.objects {
        match *o {
            Object::Box { min, max, .. } => {
                footprints.push(vec![[min[0], min[1]], [max[0], min[1]], [max[0], max[1]], [min[0], max[1]]]);
            }
            Object::OrientedBox { center, half_size, yaw_deg, .. } => {
                let (s, c) = yaw_deg.to_radians().sin_cos();
                let pts = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .map(|(a, b)| {
                        let (x, y) = (a * half_size[0], b * half_size[1]);
                        [center[0] + c * x - s * y, center[1] + s * x + c * y]
                    })
                    .to_vec();
                footprints.push(pts);
            }
            Object::Cylinder { center, radius, .. } => {
                let pts = (0..16)
                    .map(|i| {
                        let a = std::f64::consts::TAU * f64::from(i) / 16.0;
                        [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
                    })
                    .collect();
                footprints.push(pts);
            }
            Object::Plane { .. } => {}
        }
    }
    let mut ids: Vec<u32> = results
        .iter()
        .flat_map(|r| r.identifications.iter().filter(|i| i.kept).flat_map(|i| [i.landmarks.0, i.landmarks.1]))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    TopView {
        room: Some([min, max]),
        footprints,
        truth: truth.iter().map(|p| [p.x, p.y]).collect(),
        estimate: results.iter().filter_map(|r| r.pose.ok()).map(|p| [p.x, p.y]).collect(),
        identified: ids.iter().map(|&i| map.landmarks[i as usize].pos.to_array()).collect(),
    }
}

/// Mean of the metrics of several rows (weighted by frames for shares and times).
#[must_use]
pub fn pooled(rows: &[&EvalRow]) -> RunMetrics {
    let n = rows.len().max(1) as f64;
    let frames: usize = rows.iter().map(|r| r.metrics.frames).sum();
    let localized: usize = rows.iter().map(|r| r.metrics.localized).sum();
    let ids: usize = rows.iter().map(|r| r.metrics.identifications).sum();
    let avg = |f: fn(&RunMetrics) -> f64| rows.iter().map(|r| f(&r.metrics)).filter(|v| v.is_finite()).sum::<f64>() / n;
    RunMetrics {
        frames,
        localized,
        localized_share: localized as f64 / frames.max(1) as f64,
        pos_median: avg(|m| m.pos_median),
        pos_p95: avg(|m| m.pos_p95),
        yaw_median_deg: avg(|m| m.yaw_median_deg),
        yaw_p95_deg: avg(|m| m.yaw_p95_deg),
        identifications: ids,
        precision: rows.iter().map(|r| r.metrics.precision * r.metrics.identifications as f64).sum::<f64>()
            / ids.max(1) as f64,
        ms_mean: avg(|m| m.ms_mean),
        ms_p95: avg(|m| m.ms_p95),
    }
}

/// A Markdown table row of metrics.
#[must_use]
pub fn table_row(label: &str, m: &RunMetrics) -> String {
    format!(
        "| {label} | {:.1} % | {:.1} | {:.1} | {:.2} | {:.2} | {:.1} % ({}) | {:.2} | {:.2} |",
        100.0 * m.localized_share,
        100.0 * m.pos_median,
        100.0 * m.pos_p95,
        m.yaw_median_deg,
        m.yaw_p95_deg,
        100.0 * m.precision,
        m.identifications,
        m.ms_mean,
        m.ms_p95
    )
}

/// Header of [`table_row`].
pub const TABLE_HEADER: &str = "| run | localized | pos. median (cm) | pos. p95 (cm) | yaw median (°) | yaw p95 (°) | id. precision (n) | ms/frame | ms p95 |\n|---|---|---|---|---|---|---|---|---|";

/// The evaluation report printed by `examples/tof_eval.rs`: both variants at each noise level, then the time per
/// frame as the map grows 10× and 100× (at σ = 1 cm). `progress` receives each finished line.
pub fn report(noises: &[f64], detector: CornerDetector, mut progress: impl FnMut(&str)) -> Result<String> {
    let mut out = String::new();
    let mut emit = |s: String, out: &mut String| {
        progress(&s);
        out.push_str(&s);
        out.push('\n');
    };
    emit(TABLE_HEADER.to_string(), &mut out);
    let mut map_1cm = None;
    for &sigma in noises {
        let mut cfg = EvalConfig::lab(sigma)?;
        cfg.detector = detector;
        let map = eval_map(&cfg)?;
        let rows = evaluate(&cfg, &map, &[Variant::Faithful, Variant::Invariant])?;
        for v in [Variant::Faithful, Variant::Invariant] {
            let sel: Vec<&EvalRow> = rows.iter().filter(|r| r.variant == v).collect();
            let label = format!(
                "{v:?} σ={:.1} cm (map: {} rel., {} landmarks)",
                sigma * 100.0,
                map.count(v),
                map.landmarks.len()
            );
            emit(table_row(&label, &pooled(&sel)), &mut out);
        }
        if (sigma - 0.01).abs() < 1e-9 {
            map_1cm = Some((cfg, map));
        }
    }
    if let Some((mut cfg, map)) = map_1cm {
        cfg.tests.truncate(1);
        cfg.test_seeds.truncate(1);
        emit(String::new(), &mut out);
        emit(TABLE_HEADER.replace("| run |", "| map growth (σ = 1 cm, first path) |"), &mut out);
        for variant in [Variant::Faithful, Variant::Invariant] {
            let base = TofMap::for_lookup(
                map.landmarks.clone(),
                map.relations.iter().filter(|r| r.variant == variant).copied().collect(),
            );
            for factor in [1usize, 10, 100] {
                let big = grow_map(&base, factor, 77);
                let rows = evaluate(&cfg, &big, &[variant])?;
                for r in &rows {
                    let label = format!("{variant:?} ×{factor} ({} rel.)", big.relations.len());
                    emit(table_row(&label, &r.metrics), &mut out);
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Sequence, write_sequence};
    use crate::tof::{locate_sequence, map_sequence, mapfile};

    /// The whole chain through files: simulate → map → save → load → locate, on a short run of the laboratory.
    #[test]
    fn end_to_end_through_files_localizes_the_invariant_variant() {
        let dir = std::env::temp_dir().join(format!("pg-tof-e2e-{}", std::process::id()));
        let map_traj = Trajectory::concat(&[
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, true, 0.0).unwrap(),
            Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], 90, false, 0.0).unwrap(),
        ]);
        let test_traj = Trajectory::ellipse([4.0, 3.0], [1.9, 1.1], 20, true, 0.37).unwrap();
        let base = SimConfig {
            scene: Scene::laboratory(),
            camera: TofCamera::default(),
            mounting: Mounting::default(),
            trajectory: map_traj,
            seed: 5,
        };
        write_sequence(dir.join("map"), &base, |_| {}).unwrap();
        write_sequence(dir.join("test"), &SimConfig { trajectory: test_traj, seed: 6, ..base.clone() }, |_| {})
            .unwrap();
        let p = TofParams { variant: Variant::Invariant, ..TofParams::default() };
        let map = map_sequence(&Sequence::open(dir.join("map")).unwrap(), &p).unwrap();
        mapfile::save(dir.join("lab.map"), &map, &p).unwrap();
        let (map, q) = mapfile::load(dir.join("lab.map")).unwrap();
        assert_eq!(q, p);
        let seq = Sequence::open(dir.join("test")).unwrap();
        let loc = Localizer::new(map, TofParams { mounting: seq.info.mounting, ..p }).unwrap();
        let (results, traj, ms) = locate_sequence(&loc, &seq, |_| {}).unwrap();
        assert_eq!(ms.len(), results.len());
        let gt = seq.ground_truth.clone().unwrap();
        let m = metrics(&results, &gt.poses, &loc.map, &vec![0.0; results.len()]);
        // Tolerances: a smaller map (180 frames) than the evaluation's 480, so looser than the issue's goals
        // (2 cm / 0.5° / 95 %): at least 80 % localized, median error under 10 cm and 3°.
        assert!(m.localized_share >= 0.8, "{m:?}");
        assert!(m.pos_median < 0.10 && m.yaw_median_deg < 3.0, "{m:?}");
        assert_eq!(traj.poses.len(), m.localized);
        let view = top_view(&seq_scene(&dir), &gt.poses, &results, &loc.map);
        assert_eq!((view.truth.len(), view.estimate.len()), (20, m.localized));
        assert!(!view.identified.is_empty() && view.footprints.len() > 50);
        std::fs::remove_dir_all(&dir).ok();
    }

    fn seq_scene(dir: &std::path::Path) -> Scene {
        Scene::load(dir.join("test/scene.json")).unwrap()
    }

    #[test]
    fn grown_maps_keep_the_original_relations() {
        let lm = vec![
            super::super::Landmark { pos: DVec3::new(0.0, 0.0, 0.5), count: 3 },
            super::super::Landmark { pos: DVec3::new(1.0, 0.0, 0.5), count: 3 },
            super::super::Landmark { pos: DVec3::new(0.0, 1.0, 0.9), count: 3 },
        ];
        let rel = vec![StoredRelation { variant: Variant::Invariant, level: 1, a: 0, b: 1, desc: [1.0, 0.0, 0.5] }];
        let m = TofMap::for_lookup(lm, rel.clone());
        let g = grow_map(&m, 10, 1);
        assert_eq!(g.relations.len(), 10);
        assert_eq!(g.relations[0], rel[0]);
        assert!(g.relations.iter().all(|r| r.a != r.b && (r.a as usize) < 3 && (r.b as usize) < 3));
    }
}
