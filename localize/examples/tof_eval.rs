//! Prints the evaluation table of the ToF localizer on the simulated laboratory: both variants at range noise
//! 0.5, 1 and 2 cm, then the time per frame as the map grows 10× and 100×.
//!
//! Run: `cargo run --release -p peregrine-localize --example tof_eval`. Time is measured at 1 thread.

fn main() -> Result<(), peregrine_localize::Error> {
    use peregrine_localize::tof::{eval, harris_corners};
    eval::report(&[0.005, 0.01, 0.02], harris_corners, |line| println!("{line}"))?;
    Ok(())
}
