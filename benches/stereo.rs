//! Criterion benches of the stereo family (StereoBM 64/15 on the image and a copy shifted 8 px left)
//! at 640×480 and 1920×1080, 1 and 2 threads. Run with `cargo bench --bench stereo`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn stereo(c: &mut Criterion) {
    common::bench_family(c, common::Family::Stereo, "stereo");
}

criterion_group!(benches, stereo);
criterion_main!(benches);
