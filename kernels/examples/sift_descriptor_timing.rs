//! Per-keypoint descriptor time of SIFT: `detect_and_compute` minus `detect`, interleaved, thread-CPU medians.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example sift_descriptor_timing -- IMG.npy [--runs N]
//! ```
//! `IMG.npy` is an H×W u8 image (as for `sift_timing`). Both calls run on one thread, alternating, `N` times each
//! after a warm-up; the difference of the medians of their thread-CPU times is the descriptor stage (the
//! descriptors reuse the detection's pyramid), printed in total and per keypoint.

use peregrine_kernels::io;
use peregrine_kernels::sift::{Sift, SiftParams};

/// CPU time of the calling thread in ms (Linux `/proc/thread-self/schedstat`), or NaN where unavailable.
fn thread_cpu_ms() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-6)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut inputs = Vec::new();
    let mut runs = 15;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().and_then(|s| s.parse().ok()).unwrap_or(runs),
            _ => inputs.push(a),
        }
    }
    let sift = Sift::new(SiftParams::default()).expect("default parameters are valid");
    for path in &inputs {
        let img = match io::read_npy(std::path::Path::new(path)) {
            Ok(io::AnyImage::U8(i)) => i,
            Ok(_) => panic!("{path}: expected a u8 image"),
            Err(e) => panic!("{e}"),
        };
        let (detect, full, n) = peregrine_kernels::par::with_threads(1, || {
            let n = sift.detect(img.view(), None).expect("sift").len();
            drop(sift.detect_and_compute(img.view(), None).expect("sift"));
            let (mut d, mut f) = (Vec::new(), Vec::new());
            for _ in 0..runs {
                let c = thread_cpu_ms();
                drop(sift.detect(img.view(), None).expect("sift"));
                d.push(thread_cpu_ms() - c);
                let c = thread_cpu_ms();
                drop(sift.detect_and_compute(img.view(), None).expect("sift"));
                f.push(thread_cpu_ms() - c);
            }
            (median(d), median(f), n)
        });
        println!(
            "{path}: {}x{} keypoints {n}: detect {detect:.2} ms, detect_and_compute {full:.2} ms, descriptors {:.2} ms = {:.2} us per keypoint (thread CPU, medians of {runs})",
            img.width(),
            img.height(),
            full - detect,
            (full - detect) * 1e3 / n as f64
        );
    }
}
