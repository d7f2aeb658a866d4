//! Timing of the brute-force matcher (`BFMatcher(NORM_L2).knnMatch(k = 2)`), for A/B comparisons.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example match_timing -- [Q.npy T.npy] [--runs N] [--threads T]
//! ```
//! Always times the bench's `bf_knn_match_2000x5000` inputs (2000 × 5000 seeded 128-float integer descriptors,
//! the LCG of `src/cli/kernels.rs`), and the same plus 0.5 (non-integers: the f32 path); with two f32 `.npy` descriptor files (rows = descriptors) it times those too
//! (e.g. SIFT descriptors of the bench image and of the image resized 1.5×). Prints the minimum and median wall
//! time of `runs` calls (after a warm-up) inside a `T`-thread pool, the minimum CPU time of the pool thread (all
//! of the work at 1 thread: steadier than the wall clock on a loaded machine), and a checksum of every (train, distance bits)
//! so that two builds can be checked to give identical results; a last line checksums a general-float case
//! (non-integer values, where the summation order shows in the low bits).

use peregrine_kernels::matching::{BfMatcher, DMatch};
use peregrine_kernels::{Image, io, par};
use std::time::Instant;

fn lcg_descriptors(n: usize, seed: u64, scale: f32, offset: f32) -> Image<f32> {
    let mut s = seed;
    let data = (0..n * 128)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            f32::from((s >> 56) as u8) * scale + offset
        })
        .collect();
    Image::from_vec(128, n, data).expect("n × 128 elements")
}

/// CPU time of the calling thread in ms (Linux `/proc/thread-self/schedstat`), or NaN where unavailable: on a
/// loaded machine steadier than the wall clock for a 1-thread run (the pool thread runs all of the work).
fn thread_cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-6)
}

fn checksum(knn: &[Vec<DMatch>]) -> u64 {
    let mut h = 0xcbf29ce484222325u64;
    for m in knn.iter().flatten() {
        for v in [m.query as u64, m.train as u64, u64::from(m.distance.to_bits())] {
            h = (h ^ v).wrapping_mul(0x100000001b3);
        }
    }
    h
}

fn time(name: &str, q: &Image<f32>, t: &Image<f32>, runs: usize, threads: usize) {
    let m = BfMatcher::default();
    par::with_threads(threads, || {
        let knn = m.knn_match(q.view(), t.view(), 2).expect("valid inputs");
        let (mut ms, mut cpu): (Vec<f64>, Vec<f64>) = (0..runs)
            .map(|_| {
                let (s, c) = (Instant::now(), thread_cpu_ms());
                std::hint::black_box(m.knn_match(q.view(), t.view(), 2).expect("valid inputs"));
                (s.elapsed().as_secs_f64() * 1e3, thread_cpu_ms() - c)
            })
            .unzip();
        ms.sort_by(f64::total_cmp);
        cpu.sort_by(f64::total_cmp);
        let pairs = (q.height() * t.height() * q.width()) as f64;
        println!(
            "{name} {}x{} threads {threads}: min {:.2} ms  median {:.2} ms  cpu min {:.2} ms  ({:.2} pairs/ns at min)  \
             checksum {:016x}",
            q.height(),
            t.height(),
            ms[0],
            ms[ms.len() / 2],
            cpu[0],
            pairs / (ms[0] * 1e6),
            checksum(&knn)
        );
    });
}

fn main() {
    let mut files = Vec::new();
    let mut runs = 7;
    let mut threads = 1;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().and_then(|s| s.parse().ok()).unwrap_or(runs),
            "--threads" => threads = args.next().and_then(|s| s.parse().ok()).unwrap_or(threads),
            _ => files.push(a),
        }
    }
    let runs = runs.max(1);
    time("bench", &lcg_descriptors(2000, 1, 1.0, 0.0), &lcg_descriptors(5000, 2, 1.0, 0.0), runs, threads);
    // The same values + 0.5: not integers, so AVX2 builds take the f32 path instead of the exact integer one.
    time("bench+0.5", &lcg_descriptors(2000, 1, 1.0, 0.5), &lcg_descriptors(5000, 2, 1.0, 0.5), runs, threads);
    if let [qf, tf] = &files[..] {
        let load = |p: &str| match io::read_npy(p).expect("readable .npy") {
            io::AnyImage::F32(img) => img,
            _ => panic!("{p}: f32 descriptors expected"),
        };
        time("files", &load(qf), &load(tf), runs, threads);
    }
    let (q, t) = (lcg_descriptors(300, 7, 0.0137, -1.1), lcg_descriptors(700, 8, 0.0137, -1.1));
    let knn = BfMatcher::default().knn_match(q.view(), t.view(), 2).expect("valid inputs");
    println!("general floats 300x700 checksum {:016x}", checksum(&knn));
}
