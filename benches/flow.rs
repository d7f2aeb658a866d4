//! Criterion benches of the flow family (pyrDown, buildOpticalFlowPyramid, calcOpticalFlowPyrLK)
//! at 640×480 and 1920×1080, 1 and 2 threads. Run with `cargo bench --bench flow`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn flow(c: &mut Criterion) {
    common::bench_family(c, common::Family::Flow, "flow");
}

criterion_group!(benches, flow);
criterion_main!(benches);
