//! The one switch for row parallelism.
//!
//! Kernels split their output into bands of whole rows and hand each band to [`row_bands`]. When the current rayon
//! pool has one thread (or the image is small) the bands run in order on the calling thread; otherwise they run on
//! the pool. A kernel's rows never depend on where a band starts, so the result is identical whatever the thread
//! count: tests check this by running each kernel in a 1-thread and a 3-thread pool.
//!
//! To choose the thread count, run the call inside `rayon::ThreadPoolBuilder::new().num_threads(n).build()?.install(..)`.

use rayon::prelude::*;

/// Below this many output elements a kernel runs on the calling thread.
const MIN_PARALLEL_ELEMS: usize = 32 * 1024;

/// Number of threads the current rayon pool offers.
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// Calls `f(y0..y1, band)` for bands of consecutive rows of `out` (`width` elements per row, packed), where `band`
/// is `out[y0 * width .. y1 * width]`. Runs the bands in parallel when the pool has more than one thread.
pub fn row_bands<T, F>(out: &mut [T], width: usize, f: F)
where
    T: Send,
    F: Fn(std::ops::Range<usize>, &mut [T]) + Sync + Send,
{
    if width == 0 || out.is_empty() {
        return;
    }
    let height = out.len() / width;
    let n = threads();
    if n <= 1 || out.len() < MIN_PARALLEL_ELEMS || height < 2 {
        f(0..height, out);
        return;
    }
    // A few bands per thread for load balance; at least 8 rows per band so per-band set-up stays small.
    let rows_per_band = height.div_ceil(n * 4).max(8).min(height);
    out.par_chunks_mut(rows_per_band * width).enumerate().for_each(|(i, band)| {
        let y0 = i * rows_per_band;
        let y1 = y0 + band.len() / width;
        f(y0..y1, band);
    });
}

/// Runs `f` inside a rayon pool of `threads` threads (used by tests and the bench harness).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    match rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build() {
        Ok(pool) => pool.install(f),
        // Building a pool only fails when the OS refuses threads; run on the caller then.
        Err(_) => f(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_cover_every_row_once() {
        for threads in [1, 3] {
            let mut out = vec![0u32; 300 * 257];
            with_threads(threads, || {
                row_bands(&mut out, 300, |rows, band| {
                    for (i, y) in rows.enumerate() {
                        for v in &mut band[i * 300..(i + 1) * 300] {
                            *v += y as u32 + 1;
                        }
                    }
                })
            });
            for (y, r) in out.chunks(300).enumerate() {
                assert!(r.iter().all(|&v| v == y as u32 + 1));
            }
        }
    }
}
