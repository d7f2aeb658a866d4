//! Times `stereo_sgbm` (64 disparities, block 5) on a pair, median of N runs, in a rayon pool of T threads.
//!
//! ```text
//! cargo run --release -p peregrine-stereo --example sgbm_timing -- LEFT.png RIGHT.png [sgbm|3way] [RUNS] [THREADS]
//! ```
//! Prints `stereo_sgbm MODE WxH threads T: median M ms`. Used as the driver for `perf record -e cpu-clock`.

use std::time::Instant;

use peregrine_kernels::io;
use peregrine_stereo::sgbm::{SgbmMode, StereoSgbm};

const USAGE: &str = "usage: sgbm_timing LEFT RIGHT [sgbm|3way] [RUNS] [THREADS]";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let l = io::load_gray_u8(a.get(1).ok_or(USAGE)?)?;
    let r = io::load_gray_u8(a.get(2).ok_or(USAGE)?)?;
    let mode = match a.get(3).map(String::as_str) {
        None | Some("sgbm") => SgbmMode::Sgbm,
        Some("3way") => SgbmMode::ThreeWay,
        Some(_) => return Err(USAGE.into()),
    };
    let runs: usize = a.get(4).map_or(Ok(30), |s| s.parse())?;
    let threads: usize = a.get(5).map_or(Ok(1), |s| s.parse())?;
    let m = StereoSgbm { num_disparities: 64, block_size: 5, mode, ..StereoSgbm::default() };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let mut t = pool.install(|| -> Result<Vec<f64>, peregrine_stereo::Error> {
        let mut v = Vec::with_capacity(runs);
        for _ in 0..2 {
            std::hint::black_box(m.compute(l.view(), r.view())?);
        }
        for _ in 0..runs {
            let s = Instant::now();
            let d = m.compute(l.view(), r.view())?;
            v.push(s.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(d);
        }
        Ok(v)
    })?;
    t.sort_by(f64::total_cmp);
    println!("stereo_sgbm {mode:?} {}x{} threads {threads}: median {:.2} ms", l.width(), l.height(), t[t.len() / 2]);
    Ok(())
}
