//! The pyramid's image buffers, kept by a [`Sift`](super::Sift) between calls.
//!
//! A 1920×1080 input makes a 3840×2160 octave 0 of eleven f32 images (Gaussian and DoG), 33 MB each. Allocations
//! that large come from fresh `mmap`ed pages on every call, and the kernel zeroes each page on first touch: on
//! this project's machines that page-fault work took 13–22 % of a `detect_and_compute` (perf, software clock).
//! Handing the buffers back after a call and taking them again on the next avoids it; the contents of a reused
//! buffer are never read (every image is written in full before use), so results do not change.

use std::sync::{Mutex, PoisonError};

use crate::image::Image;

/// Free f32 buffers; `take` gives the smallest that is large enough.
#[derive(Default)]
pub(crate) struct Pool(Mutex<Vec<Vec<f32>>>);

impl Pool {
    /// An empty vector (`len() == 0`) with capacity ≥ `n`: the smallest free buffer that fits, else a new one.
    /// When none fits, the largest free buffer is dropped as well, so that a change of image size does not leave
    /// the pool holding buffers of both sizes.
    pub(crate) fn take(&self, n: usize) -> Vec<f32> {
        let mut free = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let fit = (0..free.len()).filter(|&i| free[i].capacity() >= n).min_by_key(|&i| free[i].capacity());
        match fit {
            Some(i) => {
                let mut v = free.swap_remove(i);
                v.clear();
                v
            }
            None => {
                if let Some(i) = (0..free.len()).max_by_key(|&i| free[i].capacity()) {
                    drop(free.swap_remove(i));
                }
                Vec::with_capacity(n)
            }
        }
    }

    /// Returns images' buffers for later calls.
    pub(crate) fn give(&self, imgs: impl IntoIterator<Item = Image<f32>>) {
        let mut free = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        free.extend(imgs.into_iter().map(Image::into_vec).filter(|v| v.capacity() > 0));
    }

    /// Returns one buffer.
    pub(crate) fn give_vec(&self, v: Vec<f32>) {
        if v.capacity() > 0 {
            self.0.lock().unwrap_or_else(PoisonError::into_inner).push(v);
        }
    }

    /// Frees every buffer.
    pub(crate) fn clear(&self) {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).clear();
    }

    /// Number of free buffers and their total size in bytes.
    pub(crate) fn held(&self) -> (usize, usize) {
        let free = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        (free.len(), free.iter().map(|v| v.capacity() * size_of::<f32>()).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn takes_the_smallest_fit_and_drops_a_misfit() {
        let p = Pool::default();
        p.give_vec(Vec::with_capacity(100));
        p.give_vec(Vec::with_capacity(10));
        assert!(p.take(5).capacity() >= 10 && p.held().0 == 1);
        // Nothing fits 1000: the 100 buffer is dropped and a new one made.
        assert!(p.take(1000).capacity() >= 1000);
        assert_eq!(p.held(), (0, 0));
    }
}
