//! Criterion benches of the filter family (equalizeHist, GaussianBlur u8/f32, Sobel, Scharr) at 640×480 and
//! 1920×1080, 1 and 2 threads. Run with `cargo bench --bench filters`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn filters(c: &mut Criterion) {
    common::bench_family(c, common::Family::Filters, "filters");
}

criterion_group!(benches, filters);
criterion_main!(benches);
