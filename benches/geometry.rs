//! Criterion benches of the geometry family (solve_pnp and solve_pnp_ransac on the seeded synthetic problem of
//! `src/cli/kernels.rs`, camera from the bench size) at 640×480 and 1920×1080, 1 and 2 threads.
//! Run with `cargo bench --bench geometry`.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};

fn geometry(c: &mut Criterion) {
    common::bench_family(c, common::Family::Geometry, "geometry");
}

criterion_group!(benches, geometry);
criterion_main!(benches);
