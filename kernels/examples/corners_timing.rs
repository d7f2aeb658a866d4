//! Timing (and parity dumps) of the corner kernels.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example corners_timing -- IMG.npy [IMG.npy ...] [--dump DIR] [--runs N]
//! ```
//! Each input is an H×W u8 `.npy`. For each it prints the median time (after warm-up, inside a 1-thread pool) of
//! `corner_harris` (block 3, ksize 3, k 0.04), `corner_min_eigen_val` (block 3, ksize 3) and `good_features_to_track`
//! (max 500, quality 0.01, min distance 7, min-eig). With `--dump DIR` it also writes, per input stem, the responses
//! for a few (block, ksize) settings and the GFTT corner lists as `.npy`, for the python parity check.

use peregrine_kernels::features::{GfttParams, corner_harris, corner_min_eigen_val, good_features_to_track};
use peregrine_kernels::{Border, Image, io, par};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..3 {
        f();
    }
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn gftt_dump(dir: &Path, name: &str, img: &Image<u8>, p: &GfttParams, mask: Option<&Image<u8>>) {
    let c = good_features_to_track(img.view(), mask.map(|m| m.view()), p).expect("gftt");
    let flat: Vec<f32> = c.iter().flat_map(|c| [c.x, c.y, c.response]).collect();
    io::write_npy_array(dir.join(name), &[c.len() as u64, 3], &flat).expect("write");
}

fn main() {
    let mut inputs = Vec::new();
    let mut dump: Option<PathBuf> = None;
    let mut runs = 31;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--dump" => dump = args.next().map(PathBuf::from),
            "--runs" => runs = args.next().and_then(|s| s.parse().ok()).unwrap_or(runs),
            _ => inputs.push(PathBuf::from(a)),
        }
    }
    for path in &inputs {
        let img = match io::read_npy(path) {
            Ok(io::AnyImage::U8(i)) => i,
            Ok(_) => panic!("{}: expected a u8 image", path.display()),
            Err(e) => panic!("{e}"),
        };
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let v = img.view();
        let gp = GfttParams { max_corners: 500, quality_level: 0.01, min_distance: 7.0, ..Default::default() };
        let (th, tm, tg) = par::with_threads(1, || {
            (
                median_ms(runs, || drop(corner_harris(v, 3, 3, 0.04, Border::Reflect101).unwrap())),
                median_ms(runs, || drop(corner_min_eigen_val(v, 3, 3, Border::Reflect101).unwrap())),
                median_ms(runs, || drop(good_features_to_track(v, None, &gp).unwrap())),
            )
        });
        let t2 = par::with_threads(2, || {
            median_ms(runs, || drop(corner_harris(v, 3, 3, 0.04, Border::Reflect101).unwrap()))
        });
        println!(
            "{stem} {}x{}: harris {th:.3} ms, min_eig {tm:.3} ms, gftt {tg:.3} ms (1 thread); harris {t2:.3} ms (2 threads)",
            img.width(),
            img.height()
        );
        if let Some(dir) = &dump {
            std::fs::create_dir_all(dir).unwrap();
            for (b, k) in [(1, 3), (2, 3), (3, 3), (4, 5), (5, 7), (7, 3), (3, 1), (3, -1), (2, 1)] {
                let h = corner_harris(v, b, k, 0.04, Border::Reflect101).unwrap();
                io::write_npy(dir.join(format!("{stem}_harris_b{b}_k{k}.npy")), &h).unwrap();
                let m = corner_min_eigen_val(v, b, k, Border::Reflect101).unwrap();
                io::write_npy(dir.join(format!("{stem}_mineig_b{b}_k{k}.npy")), &m).unwrap();
            }
            for (bi, border) in [(0, Border::Constant(0.0)), (1, Border::Replicate), (2, Border::Reflect)] {
                let h = corner_harris(v, 3, 3, 0.04, border).unwrap();
                io::write_npy(dir.join(format!("{stem}_harris_border{bi}.npy")), &h).unwrap();
            }
            let f = img.map(|p| f32::from(p) / 255.0);
            io::write_npy(
                dir.join(format!("{stem}_mineig_f32.npy")),
                &corner_min_eigen_val(f.view(), 3, 3, Border::Reflect101).unwrap(),
            )
            .unwrap();
            gftt_dump(dir, &format!("{stem}_gftt_a.npy"), &img, &gp, None);
            let p = GfttParams { max_corners: 0, min_distance: 0.0, ..gp };
            gftt_dump(dir, &format!("{stem}_gftt_b.npy"), &img, &p, None);
            let p = GfttParams { max_corners: 300, min_distance: 10.0, use_harris: true, ..gp };
            gftt_dump(dir, &format!("{stem}_gftt_c.npy"), &img, &p, None);
            let mask = Image::from_fn(img.width(), img.height(), |x, y| u8::from((x / 50 + y / 40) % 3 != 0));
            let p = GfttParams { max_corners: 0, min_distance: 4.5, quality_level: 0.02, ..gp };
            gftt_dump(dir, &format!("{stem}_gftt_d.npy"), &img, &p, Some(&mask));
            let p = GfttParams {
                max_corners: 0,
                min_distance: 1.0,
                quality_level: 0.001,
                block_size: 5,
                gradient_size: 5,
                use_harris: true,
                ..gp
            };
            gftt_dump(dir, &format!("{stem}_gftt_e.npy"), &img, &p, None);
        }
    }
}
