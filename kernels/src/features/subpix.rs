//! Sub-pixel corner refinement (OpenCV `cornerSubPix`). STUB: being written.

use crate::features::CornerInput;
use crate::{ImageView, Result, TermCriteria};

/// Parameters of [`corner_sub_pix`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubPixParams {
    /// Half of the search window, (w, h): the window is (2w+1)×(2h+1) (default (5, 5)).
    pub win_size: (usize, usize),
    /// Half of the dead zone in the middle, or (-1, -1) for none (default).
    pub zero_zone: (i32, i32),
    /// Stop after `max_count` iterations or when the step is below `epsilon` (default 30, 0.01).
    pub criteria: TermCriteria,
}

impl Default for SubPixParams {
    fn default() -> Self {
        SubPixParams { win_size: (5, 5), zero_zone: (-1, -1), criteria: TermCriteria::new(30, 0.01) }
    }
}

/// OpenCV `cornerSubPix(image, corners, winSize, zeroZone, criteria)`: refines `corners` in place.
pub fn corner_sub_pix<T: CornerInput>(
    src: ImageView<'_, T>,
    corners: &mut [glam::Vec2],
    params: &SubPixParams,
) -> Result<()> {
    let _ = (src, corners, params);
    unimplemented!("corner_sub_pix")
}
