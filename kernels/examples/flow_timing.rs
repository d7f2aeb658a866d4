//! Times `calc_optical_flow_pyr_lk`, `build_optical_flow_pyramid` and `pyr_down` at 1 and 2 threads.
//!
//! `cargo run --release -p peregrine-kernels --example flow_timing -- <dir> [runs]`
//!
//! `<dir>` holds `t{W}x{H}_{a,b,pts}.npy` (a real image, the same image shifted by (2.5, 1.5) px with bilinear
//! interpolation, 500 GFTT points), written by the comparison script that times cv2 on the same inputs. Prints the
//! median time of `runs` runs per kernel, size and thread count.

use glam::Vec2;
use peregrine_kernels::flow::{LkParams, build_optical_flow_pyramid, calc_optical_flow_pyr_lk};
use peregrine_kernels::io::{read_npy, read_npy_array};
use peregrine_kernels::par::with_threads;
use peregrine_kernels::pyramid::pyr_down;
use std::hint::black_box;
use std::time::Instant;

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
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

fn main() -> peregrine_kernels::Result<()> {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "/work/wt/flow-scratch/timing".into());
    let runs: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    for (w, h) in [(640, 480), (1920, 1080)] {
        let a = read_npy(format!("{dir}/t{w}x{h}_a.npy"))?.to_u8_saturating();
        let b = read_npy(format!("{dir}/t{w}x{h}_b.npy"))?.to_u8_saturating();
        let pa = read_npy_array(format!("{dir}/t{w}x{h}_pts.npy"))?;
        let pts: Vec<Vec2> = pa.data.chunks_exact(2).map(|c| Vec2::new(c[0] as f32, c[1] as f32)).collect();
        let params = LkParams::default();
        for threads in [1, 2] {
            with_threads(threads, || -> peregrine_kernels::Result<()> {
                let lk = median_ms(runs, || {
                    black_box(calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).expect("lk"));
                });
                let pyr = median_ms(runs, || {
                    black_box(build_optical_flow_pyramid(a.view(), (21, 21), 3, true).expect("pyr"));
                });
                let down = median_ms(runs, || {
                    black_box(pyr_down(a.view()).expect("down"));
                });
                println!("{w}x{h} T={threads} pts={} lk_ms={lk:.3} pyr_ms={pyr:.3} pyrdown_ms={down:.3}", pts.len());
                Ok(())
            })?;
        }
    }
    Ok(())
}
