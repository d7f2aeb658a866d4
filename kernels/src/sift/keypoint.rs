//! The keypoint type and OpenCV's `KeyPointsFilter` steps that SIFT uses.
//!
//! ```text
//! remove_duplicated_sorted: sort by (x↑, y↑, size↓, angle↑, response↓, octave↓, class_id↓),
//!                           then drop a keypoint equal to its predecessor in (x, y, size, angle)
//! retain_best(n):           if len > n: nth_element by response↓, keep the first n and every later one
//!                           whose response equals the n-th (ties at the cut are kept)
//! run_by_pixels_mask:       drop keypoints with mask[(int)(y + 0.5)][(int)(x + 0.5)] == 0
//! ```
//! Matches `KeyPointsFilter::removeDuplicatedSorted`, `retainBest` and `runByPixelsMask` (keypoint.cpp). The order
//! `retain_best` leaves is OpenCV's `nth_element` order there, which is unspecified; here it is the sorted order
//! filtered, so compare as sets when `nfeatures > 0`.

use std::cmp::Ordering;

use crate::image::ImageView;

/// A keypoint as OpenCV's `cv::KeyPoint`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyPoint {
    /// Column of the centre, in input-image pixels.
    pub x: f32,
    /// Row of the centre, in input-image pixels.
    pub y: f32,
    /// Diameter of the meaningful neighbourhood.
    pub size: f32,
    /// Orientation in degrees, [0, 360), counter-clockwise in image coordinates with y down as OpenCV's.
    pub angle: f32,
    /// Detector response (SIFT: |interpolated DoG contrast|).
    pub response: f32,
    /// OpenCV's packed octave: `octave & 255` is the octave (255 means −1), `(octave >> 8) & 255` the layer,
    /// `octave >> 16` the rounded sub-layer offset `(xi + 0.5)·255`.
    pub octave: i32,
    /// Object class (−1 when unused, as OpenCV's default).
    pub class_id: i32,
}

impl KeyPoint {
    /// The octave, layer and the factor from input pixels to that octave's pixels (`unpackOctave`).
    pub fn unpack_octave(&self) -> (i32, i32, f32) {
        let mut octave = self.octave & 255;
        let layer = (self.octave >> 8) & 255;
        if octave >= 128 {
            octave |= -128;
        }
        let scale = if octave >= 0 { 1.0 / (1u32 << octave) as f32 } else { (1u32 << -octave) as f32 };
        (octave, layer, scale)
    }
}

fn cmp_f32(a: f32, b: f32) -> Ordering {
    a.partial_cmp(&b).unwrap_or(Ordering::Equal)
}

/// OpenCV's keypoint order (`KeyPoint12_LessThan`).
pub(crate) fn opencv_order(a: &KeyPoint, b: &KeyPoint) -> Ordering {
    cmp_f32(a.x, b.x)
        .then(cmp_f32(a.y, b.y))
        .then(cmp_f32(b.size, a.size))
        .then(cmp_f32(a.angle, b.angle))
        .then(cmp_f32(b.response, a.response))
        .then(b.octave.cmp(&a.octave))
        .then(b.class_id.cmp(&a.class_id))
}

/// `KeyPointsFilter::removeDuplicatedSorted`.
pub(crate) fn remove_duplicated_sorted(kps: &mut Vec<KeyPoint>) {
    kps.sort_by(opencv_order);
    kps.dedup_by(|b, a| a.x == b.x && a.y == b.y && a.size == b.size && a.angle == b.angle);
}

/// `KeyPointsFilter::retainBest(kps, n)`: the `n` strongest, plus the ties of the `n`-th.
pub(crate) fn retain_best(kps: &mut Vec<KeyPoint>, n: usize) {
    if kps.len() <= n {
        return;
    }
    if n == 0 {
        kps.clear();
        return;
    }
    let mut resp: Vec<f32> = kps.iter().map(|k| k.response).collect();
    resp.select_nth_unstable_by(n - 1, |a, b| cmp_f32(*b, *a));
    let cut = resp[n - 1];
    // The n strongest all have response >= cut; OpenCV then keeps every later one equal to the cut as well.
    kps.retain(|k| k.response >= cut);
}

/// `KeyPointsFilter::runByPixelsMask`.
pub(crate) fn run_by_pixels_mask(kps: &mut Vec<KeyPoint>, mask: ImageView<'_, u8>) {
    kps.retain(|k| {
        let (x, y) = ((k.x + 0.5) as usize, (k.y + 0.5) as usize);
        mask.get(x, y).is_some_and(|m| m != 0)
    });
}
