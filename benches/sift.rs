//! Criterion benches of the SIFT family (`SIFT_create().detectAndCompute`, defaults) at 640×480 and 1920×1080,
//! 1 and 2 threads. Run with `cargo bench --bench sift`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn sift(c: &mut Criterion) {
    common::bench_family(c, common::Family::Sift, "sift");
}

criterion_group!(benches, sift);
criterion_main!(benches);
