//! Times `stereo_bm` (64 disparities, block 15) on a pair, median of N runs, in a rayon pool of T threads.
//!
//! ```text
//! cargo run --release -p peregrine-stereo --example bm_timing -- LEFT.png RIGHT.png [RUNS] [THREADS]
//! ```
//! Prints `stereo_bm WxH threads T: median M ms`. benches/stereo_gt.py's sibling `bm_timing.py` times cv2 alike.

use std::time::Instant;

use peregrine_kernels::io;
use peregrine_stereo::bm::{StereoBmParams, stereo_bm};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let l = io::load_gray_u8(a.get(1).ok_or("usage: bm_timing LEFT RIGHT [RUNS] [THREADS]")?)?;
    let r = io::load_gray_u8(a.get(2).ok_or("usage: bm_timing LEFT RIGHT [RUNS] [THREADS]")?)?;
    let runs: usize = a.get(3).map_or(Ok(30), |s| s.parse())?;
    let threads: usize = a.get(4).map_or(Ok(1), |s| s.parse())?;
    let p = StereoBmParams { num_disparities: 64, block_size: 15, ..Default::default() };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let mut t = pool.install(|| -> Result<Vec<f64>, peregrine_stereo::Error> {
        let mut v = Vec::with_capacity(runs);
        for _ in 0..3 {
            std::hint::black_box(stereo_bm(l.view(), r.view(), &p)?);
        }
        for _ in 0..runs {
            let s = Instant::now();
            let d = stereo_bm(l.view(), r.view(), &p)?;
            v.push(s.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(d);
        }
        Ok(v)
    })?;
    t.sort_by(f64::total_cmp);
    println!("stereo_bm {}x{} threads {threads}: median {:.2} ms", l.width(), l.height(), t[t.len() / 2]);
    Ok(())
}
