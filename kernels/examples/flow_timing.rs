//! Times `calc_optical_flow_pyr_lk`, `build_optical_flow_pyramid` and `pyr_down` at 1 and 2 threads.
//!
//! `cargo run --release -p peregrine-kernels --example flow_timing -- <dir> [runs] [kernels] [sizes] [threads]`
//!
//! `<dir>` holds `t{W}x{H}_{a,b,pts}.npy` (a real image, the same image shifted by (2.5, 1.5) px with bilinear
//! interpolation, 500 GFTT points; `cv2.resize(INTER_AREA)`, `cv2.warpAffine`, `cv2.goodFeaturesToTrack(a, 500,
//! 0.01, 7)` of the bench photo). `kernels` is a comma list of `lk,pyr,down` (default all), `sizes` of `640x480`,
//! `1920x1080`, `threads` of thread counts. Prints, per kernel, size and thread count, the median and 10th-percentile
//! wall time (the low percentile is steadier on a loaded machine) and the median CPU time of the calling thread.

use glam::Vec2;
use peregrine_kernels::flow::{LkParams, build_optical_flow_pyramid, calc_optical_flow_pyr_lk};
use peregrine_kernels::io::{read_npy, read_npy_array};
use peregrine_kernels::par::with_threads;
use peregrine_kernels::pyramid::pyr_down;
use std::hint::black_box;
use std::time::Instant;

/// CPU time of the calling thread in ms (Linux `/proc/thread-self/schedstat`), or NaN where unavailable.
fn thread_cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-6)
}

/// Median and 10th percentile of the wall-clock time and median thread-CPU time of `runs` calls of `f` (after one warm-up call).
fn median_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    f();
    let (mut wall, mut cpu): (Vec<f64>, Vec<f64>) = (0..runs)
        .map(|_| {
            let (s, c) = (Instant::now(), thread_cpu_ms());
            f();
            (s.elapsed().as_secs_f64() * 1e3, thread_cpu_ms() - c)
        })
        .unzip();
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    (wall[wall.len() / 2], wall[wall.len() / 10], cpu[cpu.len() / 2])
}

fn main() -> peregrine_kernels::Result<()> {
    let arg = |i: usize| std::env::args().nth(i);
    let dir = arg(1).unwrap_or_else(|| "/tmp/lkpyr/timing".into());
    let runs: usize = arg(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let kernels = arg(3).unwrap_or_else(|| "lk,pyr,down".into());
    let sizes = arg(4).unwrap_or_else(|| "640x480,1920x1080".into());
    let threads: Vec<usize> =
        arg(5).unwrap_or_else(|| "1,2".into()).split(',').filter_map(|s| s.parse().ok()).collect();
    for size in sizes.split(',') {
        let a = read_npy(format!("{dir}/t{size}_a.npy"))?.to_u8_saturating();
        let b = read_npy(format!("{dir}/t{size}_b.npy"))?.to_u8_saturating();
        let pa = read_npy_array(format!("{dir}/t{size}_pts.npy"))?;
        let pts: Vec<Vec2> = pa.data.chunks_exact(2).map(|c| Vec2::new(c[0] as f32, c[1] as f32)).collect();
        let params = LkParams::default();
        for &t in &threads {
            with_threads(t, || {
                let mut line = format!("{size} T={t} pts={}", pts.len());
                let mut add = |name: &str, (wall, p10, cpu): (f64, f64, f64)| {
                    line += &format!(" {name}_ms={wall:.4} {name}_p10={p10:.4} {name}_cpu={cpu:.4}");
                };
                for k in kernels.split(',') {
                    match k {
                        "lk" => add(
                            "lk",
                            median_ms(runs, || {
                                black_box(
                                    calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).expect("lk"),
                                );
                            }),
                        ),
                        "pyr" => add(
                            "pyr",
                            median_ms(runs, || {
                                black_box(build_optical_flow_pyramid(a.view(), (21, 21), 3, true).expect("pyr"));
                            }),
                        ),
                        "down" => add(
                            "down",
                            median_ms(runs, || {
                                black_box(pyr_down(a.view()).expect("down"));
                            }),
                        ),
                        _ => {}
                    }
                }
                println!("{line}");
            });
        }
    }
    Ok(())
}
