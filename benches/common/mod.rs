//! Shared body of the criterion benches: every kernel of one family from the CLI's bench table
//! (`src/cli/kernels.rs`), on the bench photo resized to 640×480 and 1920×1080, in rayon pools of 1 and 2 threads.
//!
//! ```text
//! for size in [640x480, 1920x1080]: img = resize_area(bench.png, size)
//!   for threads in [1, 2]: for kernel in family: criterion times runner() inside a pool of `threads`
//! ```
//! Each bench is kept short (10 samples, 0.3 s warm-up, 1 s measurement) so `cargo bench` stays usable on a
//! shared machine; `peregrine bench` and `benches/compare_opencv.py` are the reference numbers.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion};

// The table and the resizer are modules of the `peregrine` binary; the benches compile them in directly so that
// both time exactly the same calls. Items only the binary uses are dead here, and clippy --all-targets builds the
// benches with cfg(test), where resize.rs's test module sees no #[test] harness (so its import looks unused).
#[allow(dead_code)]
#[path = "../../src/cli/kernels.rs"]
mod kernels;
#[allow(dead_code, unused_imports)]
#[path = "../../src/cli/resize.rs"]
mod resize;

pub use kernels::Family;

const SIZES: [(usize, usize); 2] = [(640, 480), (1920, 1080)];
const THREADS: [usize; 2] = [1, 2];

/// Benches every kernel of `family`.
pub fn bench_family(c: &mut Criterion, family: Family, group_name: &str) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/inputs/bench.png");
    let base = match peregrine::kernels::io::load_gray_u8(path) {
        Ok(img) => img,
        Err(e) => {
            eprintln!("skipping {group_name}: cannot load the bench image: {e}");
            return;
        }
    };
    let mut group = c.benchmark_group(group_name);
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for (w, h) in SIZES {
        let img = resize::resize_area(&base, w, h);
        for t in THREADS {
            let pool = match rayon::ThreadPoolBuilder::new().num_threads(t).build() {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("skipping {t} threads: {e}");
                    continue;
                }
            };
            for k in kernels::KERNELS.iter().filter(|k| k.family == family) {
                let mut run = match pool.install(|| (k.prepare)(&img)) {
                    Ok(r) => r,
                    Err(e) => {
                        eprintln!("skipping {}: {e}", k.name);
                        continue;
                    }
                };
                let id = BenchmarkId::new(k.name, format!("{w}x{h}/t{t}"));
                group.bench_function(id, |b| {
                    b.iter_custom(|iters| {
                        pool.install(|| {
                            let mut total = Duration::ZERO;
                            for _ in 0..iters {
                                // A kernel error here is a bug in the table (the input is a valid image).
                                total += run().unwrap_or_else(|e| panic!("{}: {e}", k.name));
                            }
                            total
                        })
                    })
                });
            }
        }
    }
    group.finish();
}
