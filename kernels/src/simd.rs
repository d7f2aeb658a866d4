//! Which implementation a kernel runs: the scalar oracle or the SIMD path.
//!
//! Every kernel keeps a safe scalar reference beside its SIMD code. The public entry points run the SIMD path unless
//! the environment variable `PEREGRINE_SIMD=scalar` is set; it can only *lower* the level, never raise it above
//! what the build supports. The instruction set of the SIMD path is fixed at compile time by `wide` (see the README,
//! "Build and SIMD"): [`build_features`] says what this build was compiled for.

use std::sync::OnceLock;

/// Implementation level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// Plain Rust, one element at a time: the oracle.
    Scalar,
    /// `wide` vectors (SSE2, AVX2 or AVX-512 lanes, whichever this build was compiled for).
    Wide,
}

/// The level public entry points use.
pub fn level() -> SimdLevel {
    static LEVEL: OnceLock<SimdLevel> = OnceLock::new();
    *LEVEL.get_or_init(|| match std::env::var("PEREGRINE_SIMD").as_deref() {
        Ok("scalar") | Ok("0") | Ok("off") => SimdLevel::Scalar,
        _ => SimdLevel::Wide,
    })
}

/// The x86 vector extensions this build was compiled with, e.g. `"avx2 fma"`, or `"baseline"`.
pub fn build_features() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "avx512f avx2 fma"
    } else if cfg!(all(target_feature = "avx2", target_feature = "fma")) {
        "avx2 fma"
    } else if cfg!(target_feature = "avx2") {
        "avx2"
    } else if cfg!(target_feature = "sse4.1") {
        "sse4.1"
    } else if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        "baseline"
    }
}
