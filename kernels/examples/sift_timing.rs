//! Timing of SIFT `detect_and_compute`, for profiling and A/B comparisons.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example sift_timing -- IMG.npy [IMG.npy ...] [--runs N] [--threads T] [--fresh]
//! ```
//! Each input is an H×W u8 `.npy` (for the bench numbers: `fixtures/inputs/bench.png` resized with
//! `cv2.INTER_AREA`, as `benches/compare_opencv.py` does). For each it prints the keypoint count, the median time
//! of `detect_and_compute` with default parameters (after warm-up, inside a `T`-thread pool, default 1), the
//! median CPU time of the pool thread that ran it (all of it at 1 thread: steadier than the wall clock on a
//! loaded machine), and a checksum of keypoints and descriptors so that two builds can be checked to give
//! identical results. With `--fresh`, every call uses a new `Sift` (a clone: no pyramid buffers kept from the
//! previous call), the cost of a one-off call (the time includes freeing the clone's buffers).

use peregrine_kernels::sift::{Sift, SiftParams};
use peregrine_kernels::{io, par};
use std::path::PathBuf;
use std::time::Instant;

/// CPU time of the calling thread in ms (Linux `/proc/thread-self/schedstat`), or NaN where unavailable. On a
/// loaded machine this is steadier than the wall clock for a 1-thread run.
fn thread_cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-6)
}

/// Medians of the wall-clock and thread-CPU times of `runs` calls of `f` (after one warm-up call).
fn median_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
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
    (wall[wall.len() / 2], cpu[cpu.len() / 2])
}

fn main() {
    let mut inputs = Vec::new();
    let mut runs = 11;
    let mut threads = 1;
    let mut fresh = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().and_then(|s| s.parse().ok()).unwrap_or(runs),
            "--threads" => threads = args.next().and_then(|s| s.parse().ok()).unwrap_or(threads),
            "--fresh" => fresh = true,
            _ => inputs.push(PathBuf::from(a)),
        }
    }
    let runs = runs.max(1);
    let sift = Sift::new(SiftParams::default()).expect("default parameters are valid");
    for path in &inputs {
        let img = match io::read_npy(path) {
            Ok(io::AnyImage::U8(i)) => i,
            Ok(_) => panic!("{}: expected a u8 image", path.display()),
            Err(e) => panic!("{e}"),
        };
        let (kps, desc) = sift.detect_and_compute(img.view(), None).expect("sift");
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut mix = |b: u32| {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        };
        for k in &kps {
            for v in [k.x, k.y, k.size, k.angle, k.response] {
                mix(v.to_bits());
            }
            mix(k.octave as u32);
        }
        for v in &desc.data {
            mix(v.to_bits());
        }
        let (ms, cpu) = par::with_threads(threads, || {
            median_ms(runs, || {
                // With --fresh, a new Sift per call: no pyramid buffers kept from the previous call.
                let own;
                let s = if fresh {
                    own = sift.clone();
                    &own
                } else {
                    &sift
                };
                drop(s.detect_and_compute(img.view(), None).expect("sift"))
            })
        });
        println!(
            "{}: {}x{} keypoints {} checksum {h:016x} threads {threads} median {ms:.2} ms (cpu of the calling thread {cpu:.2} ms), buffers kept {:.0} MB",
            path.display(),
            img.width(),
            img.height(),
            kps.len(),
            if fresh { 0.0 } else { sift.buffered_bytes() as f64 / 1e6 }
        );
    }
}
