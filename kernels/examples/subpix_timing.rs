//! Times `corner_sub_pix` at one thread, and writes refined corners for parity checks against `cv2.cornerSubPix`.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example subpix_timing -- IMAGE.npy CORNERS.npy [OUT.npy] [W] [ZZ] [RUNS] [ITERS] [EPS]
//! ```
//! `IMAGE.npy` is an H×W `uint8` or `float32` array, `CORNERS.npy` an N×2 `float32` array of (x, y) (for example
//! `cv2.goodFeaturesToTrack(...).reshape(-1, 2)`). Window half-size `W` (default 5), zero zone `ZZ` (default −1),
//! criteria `ITERS`/`EPS` (default 30 / 0.01). Prints the median over `RUNS` (default 200) refinements of a fresh
//! copy of the corners, on a 1-thread rayon pool. Only the refinement is timed.

use peregrine_kernels::features::{SubPixParams, corner_sub_pix};
use peregrine_kernels::io::{AnyImage, read_npy, read_npy_array, write_npy_array};
use peregrine_kernels::{ImageView, TermCriteria, par};
use std::time::Instant;

fn time_it<T: peregrine_kernels::features::CornerInput>(
    img: ImageView<'_, T>,
    corners: &[glam::Vec2],
    params: &SubPixParams,
    runs: usize,
) -> Result<(Vec<glam::Vec2>, f64), peregrine_kernels::Error> {
    let mut out = corners.to_vec();
    corner_sub_pix(img, &mut out, params)?;
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let mut c = corners.to_vec();
        let t = Instant::now();
        corner_sub_pix(img, &mut c, params)?;
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(&c);
    }
    times.sort_by(f64::total_cmp);
    Ok((out, times[times.len() / 2]))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: subpix_timing IMAGE.npy CORNERS.npy [OUT.npy] [W] [ZZ] [RUNS] [ITERS] [EPS]");
        std::process::exit(2);
    }
    let arg = |i: usize| args.get(i).filter(|s| s.as_str() != "-");
    let img = read_npy(&args[1])?;
    let pts = read_npy_array(&args[2])?;
    let corners: Vec<glam::Vec2> =
        pts.data.chunks_exact(2).map(|p| glam::Vec2::new(p[0] as f32, p[1] as f32)).collect();
    let w: usize = arg(4).map_or(Ok(5), |s| s.parse())?;
    let zz: i32 = arg(5).map_or(Ok(-1), |s| s.parse())?;
    let runs: usize = arg(6).map_or(Ok(200), |s| s.parse())?.max(1);
    let iters: u32 = arg(7).map_or(Ok(30), |s| s.parse())?;
    let eps: f64 = arg(8).map_or(Ok(0.01), |s| s.parse())?;
    let params = SubPixParams { win_size: (w, w), zero_zone: (zz, zz), criteria: TermCriteria::new(iters, eps) };
    let (out, median) = par::with_threads(1, || match &img {
        AnyImage::U8(i) => time_it(i.view(), &corners, &params, runs),
        AnyImage::F32(i) => time_it(i.view(), &corners, &params, runs),
        _ => Err(peregrine_kernels::Error::invalid("subpix_timing", "image", "dtype", "must be uint8 or float32")),
    })?;
    let (iw, ih) = img.size();
    println!(
        "corner_sub_pix {}x{} corners={} win={} zz={} simd={:?} ({}): median {:.3} ms over {} runs",
        iw,
        ih,
        corners.len(),
        w,
        zz,
        peregrine_kernels::simd::level(),
        peregrine_kernels::simd::build_features(),
        median * 1e3,
        runs
    );
    if let Some(path) = arg(3) {
        let flat: Vec<f32> = out.iter().flat_map(|p| [p.x, p.y]).collect();
        write_npy_array(path, &[out.len() as u64, 2], &flat)?;
    }
    Ok(())
}
