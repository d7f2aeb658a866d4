//! Ground-truth accuracy of Peregrine's StereoBM and sparse matcher on the Middlebury motorcycle pair.
//!
//! ```text
//! python3 benches/stereo_gt.py DIR                 # inputs + OpenCV's figures
//! cargo run --release -p peregrine-stereo --example stereo_gt -- DIR   # Peregrine's figures, same definitions
//! ```
//! Dense: among pixels with finite GT and a valid disparity, the share off by > 1 px and > 2 px. Sparse: GFTT
//! corners (cv2.goodFeaturesToTrack(1000, 0.01, 7)) with finite GT at the rounded pixel; median |error| and the
//! share off by > 1 px among the points the matcher accepted. `STEREO_GT_SPARSE_SWEEP=1` adds a fixed list of
//! sparse variants, `STEREO_GT_SPARSE_VARIANTS='edge=2,half=0.9;peak=0.9'` runs the given ones instead, and
//! `STEREO_GT_SPARSE_DUMP=PREFIX` writes one file per variant with a line per point.

use peregrine_kernels::Image;
use peregrine_kernels::io;
use peregrine_stereo::bm::{StereoBmParams, stereo_bm};
use peregrine_stereo::sgbm::StereoSgbm;
use peregrine_stereo::sparse::{SparseParams, match_points};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).ok_or("usage: stereo_gt DIR")?);
    let l = io::load_gray_u8(dir.join("left.png"))?;
    let r = io::load_gray_u8(dir.join("right.png"))?;
    let gt = io::read_npy_array(dir.join("gt.npy"))?;
    let corners = io::read_npy_array(dir.join("corners.npy"))?;
    let (w, h) = l.size();
    for bs in [15, 21] {
        let p = StereoBmParams { num_disparities: 64, block_size: bs, ..Default::default() };
        let d = stereo_bm(l.view(), r.view(), &p)?;
        dense_stats(&format!("StereoBM 64/{bs}"), &d, p.invalid_value(), &gt.data);
    }
    // As benches/stereo_gt.py: cv2.StereoSGBM_create(0, 64, 5), every other parameter at its default.
    let sg = StereoSgbm { num_disparities: 64, block_size: 5, ..StereoSgbm::default() };
    dense_stats("StereoSGBM 64/5", &sg.compute(l.view(), r.view())?, -16, &gt.data);
    let pts: Vec<[f32; 2]> = corners.data.chunks(2).map(|c| [c[0] as f32, c[1] as f32]).collect();
    let with_gt: Vec<([f32; 2], f64)> = pts
        .iter()
        .filter_map(|p| {
            let (x, y) = (p[0].round() as usize, p[1].round() as usize);
            let g = gt.data[y.min(h - 1) * w + x.min(w - 1)];
            g.is_finite().then_some((*p, g))
        })
        .collect();
    let d = SparseParams::default();
    let variants: Vec<(&str, SparseParams)> = if std::env::var_os("STEREO_GT_SPARSE_SWEEP").is_some() {
        vec![
            ("defaults", d.clone()),
            ("no half-window test", SparseParams { min_half_score: None, ..d.clone() }),
            ("half-window test 0.9", SparseParams { min_half_score: Some(0.9), ..d.clone() }),
            ("no edge check", SparseParams { edge_max_diff: None, ..d.clone() }),
            ("edge check 0.5 px", SparseParams { edge_max_diff: Some(0.5), ..d.clone() }),
            ("edge check 2 px", SparseParams { edge_max_diff: Some(2.0), ..d.clone() }),
            ("min refined score 0.8", SparseParams { min_refined_score: 0.8, ..d.clone() }),
            ("min refined score 0.95", SparseParams { min_refined_score: 0.95, ..d.clone() }),
            (
                "no refined-score test, no edge check",
                SparseParams { min_refined_score: -1.0, edge_max_diff: None, ..d.clone() },
            ),
            ("window 7", SparseParams { win_size: 7, ..d.clone() }),
            ("window 15", SparseParams { win_size: 15, ..d.clone() }),
        ]
    } else if let Ok(spec) = std::env::var("STEREO_GT_SPARSE_VARIANTS") {
        // "key=value,key=value;..." with keys edge (px or none), half (or none), peak, claim, score, win, lr.
        let mut v = Vec::new();
        for item in spec.split(';').filter(|s| !s.is_empty()) {
            let mut sp = d.clone();
            for kv in item.split(',') {
                let (k, val) = kv.split_once('=').ok_or("variant: key=value")?;
                let f = || val.parse::<f32>();
                match k {
                    "edge" => sp.edge_max_diff = if val == "none" { None } else { Some(f()?) },
                    "half" => sp.min_half_score = if val == "none" { None } else { Some(f()?) },
                    "peak" => sp.max_peak_ratio = Some(f()?),
                    "claim" => sp.max_claim_ratio = Some(f()?),
                    "score" => sp.min_refined_score = f()?,
                    "win" => sp.win_size = val.parse()?,
                    "lr" => sp.lr_max_diff = val.parse()?,
                    _ => return Err(format!("variant: unknown key {k}").into()),
                }
            }
            v.push((&*Box::leak(item.to_string().into_boxed_str()), sp));
        }
        v
    } else {
        vec![("defaults", d)]
    };
    let query: Vec<[f32; 2]> = with_gt.iter().map(|(p, _)| *p).collect();
    for (name, sp) in &variants {
        let t0 = std::time::Instant::now();
        let m = match_points(l.view(), r.view(), &query, sp)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut errs: Vec<f64> =
            m.iter().zip(&with_gt).filter_map(|(mm, (_, g))| mm.disparity.map(|d| (f64::from(d) - g).abs())).collect();
        if let Some(path) = std::env::var_os("STEREO_GT_SPARSE_DUMP") {
            // One line per GT corner: x y gt disparity (NaN when rejected) confidence, for the first variant.
            let mut f = String::new();
            for (mm, (p, g)) in m.iter().zip(&with_gt) {
                let d = mm.disparity.map_or(f64::NAN, f64::from);
                f += &format!("{} {} {g} {d} {}\n", p[0], p[1], mm.confidence);
            }
            std::fs::write(format!("{}.{}", path.to_string_lossy(), name.replace(' ', "_")), f)?;
        }
        errs.sort_by(f64::total_cmp);
        let n = errs.len();
        let e1 = errs.iter().filter(|&&e| e > 1.0).count();
        let e2 = errs.iter().filter(|&&e| e > 2.0).count();
        println!(
            "Peregrine sparse ({name}; win {}): {n} of {} GFTT corners with GT accepted ({:.1}%), median {:.3} px, >1 px {:.2}%, >2 px {:.2}% ({ms:.0} ms)",
            sp.win_size,
            with_gt.len(),
            100.0 * n as f64 / with_gt.len().max(1) as f64,
            errs.get(n / 2).copied().unwrap_or(f64::NAN),
            100.0 * e1 as f64 / n.max(1) as f64,
            100.0 * e2 as f64 / n.max(1) as f64
        );
    }
    Ok(())
}

/// Among pixels with finite GT and a valid disparity: the share off by > 1 px and > 2 px, and the median error.
fn dense_stats(name: &str, d: &Image<i16>, invalid: i16, gt: &[f64]) {
    let (w, h) = d.size();
    let (mut e1, mut e2, mut ngt) = (0usize, 0usize, 0usize);
    let mut errs = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let g = gt[y * w + x];
            if !g.is_finite() {
                continue;
            }
            ngt += 1;
            let v = d.row(y)[x];
            if v == invalid {
                continue;
            }
            let e = (f64::from(v) / 16.0 - g).abs();
            e1 += usize::from(e > 1.0);
            e2 += usize::from(e > 2.0);
            errs.push(e);
        }
    }
    errs.sort_by(f64::total_cmp);
    let n = errs.len().max(1) as f64;
    println!(
        "Peregrine {name}: valid {} px ({:.1}% of GT), >1 px {:.2}%, >2 px {:.2}%, median {:.3} px",
        errs.len(),
        100.0 * errs.len() as f64 / ngt.max(1) as f64,
        100.0 * e1 as f64 / n,
        100.0 * e2 as f64 / n,
        errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN)
    );
}
