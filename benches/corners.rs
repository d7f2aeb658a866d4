//! Criterion benches of the corner family (cornerHarris, cornerMinEigenVal, goodFeaturesToTrack, cornerSubPix)
//! at 640×480 and 1920×1080, 1 and 2 threads. Run with `cargo bench --bench corners`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn corners(c: &mut Criterion) {
    common::bench_family(c, common::Family::Corners, "corners");
}

criterion_group!(benches, corners);
criterion_main!(benches);
