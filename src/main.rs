//! The `peregrine` command-line program. STUB: being written.

fn main() {
    println!("peregrine {}", env!("CARGO_PKG_VERSION"));
}
