//! The pyramid's image buffers, kept by a [`Sift`](super::Sift) between calls.
//!
//! A 1920×1080 input makes a 3840×2160 octave 0 of eleven f32 images (Gaussian and DoG), 33 MB each. Allocations
//! that large come from fresh `mmap`ed pages on every call, and the kernel zeroes each page on first touch: on
//! this project's machines that page-fault work took 13–22 % of a `detect_and_compute` (perf, software clock).
//! Handing the buffers back after a call and taking them again on the next avoids it; the contents of a reused
//! buffer are never read (every image is written in full before use), so results do not change.

use std::sync::{Mutex, PoisonError};

use crate::image::Image;

/// Free f32 buffers, each marked with whether it was handed back since the last [`begin`](Pool::begin).
///
/// A call runs `begin`, takes and gives buffers, and ends with [`end`](Pool::end), which drops the buffers of
/// earlier calls that this call did not take: in a steady run (one image size) every buffer is taken again and
/// nothing is dropped; after a change of size the unused ones go. `take` hands out only buffers of `n..=2n`
/// floats (octave images differ by 4×, so each octave reuses its own size). Concurrent calls on one `Sift` share
/// the pool; they take separate buffers (results never depend on which), and one call's `end` may drop buffers
/// the other would have reused.
#[derive(Default)]
pub(crate) struct Pool(Mutex<Vec<(Vec<f32>, bool)>>);

impl Pool {
    fn free(&self) -> std::sync::MutexGuard<'_, Vec<(Vec<f32>, bool)>> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Starts a call: every free buffer becomes "from an earlier call".
    pub(crate) fn begin(&self) {
        self.free().iter_mut().for_each(|(_, fresh)| *fresh = false);
    }

    /// Ends a call: drops the buffers of earlier calls that it did not take.
    pub(crate) fn end(&self) {
        self.free().retain(|(_, fresh)| *fresh);
    }

    /// An empty vector (`len() == 0`) with capacity ≥ `n`: the smallest free buffer of capacity `n..=2n`, else a
    /// new one.
    pub(crate) fn take(&self, n: usize) -> Vec<f32> {
        if n == 0 {
            return Vec::new();
        }
        let mut free = self.free();
        let fits = |c: usize| c >= n && c / 2 <= n;
        let fit = (0..free.len()).filter(|&i| fits(free[i].0.capacity())).min_by_key(|&i| free[i].0.capacity());
        match fit {
            Some(i) => {
                let mut v = free.swap_remove(i).0;
                v.clear();
                v
            }
            None => Vec::with_capacity(n),
        }
    }

    /// Returns images' buffers.
    pub(crate) fn give(&self, imgs: impl IntoIterator<Item = Image<f32>>) {
        let mut free = self.free();
        free.extend(imgs.into_iter().map(Image::into_vec).filter(|v| v.capacity() > 0).map(|v| (v, true)));
    }

    /// Returns one buffer.
    pub(crate) fn give_vec(&self, v: Vec<f32>) {
        if v.capacity() > 0 {
            self.free().push((v, true));
        }
    }

    /// Frees every buffer.
    pub(crate) fn clear(&self) {
        self.free().clear();
    }

    /// Number of free buffers and their total size in bytes.
    pub(crate) fn held(&self) -> (usize, usize) {
        let free = self.free();
        (free.len(), free.iter().map(|(v, _)| v.capacity() * size_of::<f32>()).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn takes_a_close_fit_and_drops_what_a_call_left_unused() {
        let p = Pool::default();
        p.give_vec(Vec::with_capacity(100));
        p.give_vec(Vec::with_capacity(10));
        // 10 fits 6; 100 is more than twice 40, so 40 gets a new buffer.
        assert!((10..=12).contains(&p.take(6).capacity()));
        assert!(p.take(40).capacity() < 100);
        assert_eq!(p.held().0, 1);
        assert_eq!(p.take(0).capacity(), 0);
        // A call that takes nothing of the earlier buffers drops them at its end; what it gives back stays.
        p.begin();
        p.give_vec(Vec::with_capacity(30));
        p.end();
        assert_eq!(p.held().0, 1);
        assert!(p.take(30).capacity() >= 30);
        // A call that takes the earlier buffer keeps it.
        p.give_vec(Vec::with_capacity(50));
        p.begin();
        let v = p.take(40);
        p.give_vec(v);
        p.end();
        assert_eq!(p.held().0, 1);
        p.clear();
        assert_eq!(p.held(), (0, 0));
    }
}
