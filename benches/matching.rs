//! Criterion benches of the matching family (brute-force kNN matching), 1 and 2 threads.
//! Run with `cargo bench --bench matching`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn matching(c: &mut Criterion) {
    common::bench_family(c, common::Family::Matching, "matching");
}

criterion_group!(benches, matching);
criterion_main!(benches);
