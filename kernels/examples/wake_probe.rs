//! How long a rayon worker takes to pick up work after being idle: the question behind `pyr_down`'s 2-thread
//! speed (a 1080p call is ~0.1 ms per half, so a second thread that wakes later than that contributes nothing).
//!
//! `cargo run --release -p peregrine-kernels --example wake_probe -- [gap_us]`
//!
//! ```text
//! in a 2-thread pool, 2000 times: t0 = now; join(spin until the other closure has started (≤ 300 µs),
//!                                               record now − t0);  then stay idle (spinning) for gap_us
//! print the 10/50/90/99th percentiles of the recorded latency (300 = not picked up within 300 µs)
//! ```
//!
//! With a short gap the second worker is still searching for work and picks the job up in well under a
//! microsecond; with longer gaps it has gone to sleep and the figure is the wake-up latency of this machine (on a
//! loaded machine it is the time until the scheduler gives the worker a core).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

fn main() {
    let gap_us: u128 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(2).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("cannot build a 2-thread pool: {e}");
            return;
        }
    };
    pool.install(|| {
        let mut lat = Vec::with_capacity(2000);
        for _ in 0..2000 {
            let t0 = Instant::now();
            let got = AtomicU64::new(u64::MAX);
            rayon::join(
                || {
                    while got.load(Ordering::Relaxed) == u64::MAX && t0.elapsed().as_micros() < 300 {
                        std::hint::spin_loop();
                    }
                },
                || {
                    let t = t0.elapsed().as_nanos() as u64;
                    let _ = got.compare_exchange(u64::MAX, t, Ordering::Relaxed, Ordering::Relaxed);
                },
            );
            let v = got.load(Ordering::Relaxed);
            lat.push(if v == u64::MAX { 300_000 } else { v });
            let t = Instant::now();
            while t.elapsed().as_micros() < gap_us {
                std::hint::spin_loop();
            }
        }
        lat.sort_unstable();
        let q = |f: f64| lat[((lat.len() - 1) as f64 * f) as usize] as f64 / 1000.0;
        println!(
            "idle gap {gap_us} us: pick-up latency us p10 {:.1} p50 {:.1} p90 {:.1} p99 {:.1}",
            q(0.1),
            q(0.5),
            q(0.9),
            q(0.99)
        );
    });
}
