//! Disparity post-processing: speckle removal and the left–right consistency check of block matching.
//!
//! Both match OpenCV 5.1 (`cv::filterSpeckles`, `cv::validateDisparity`, `modules/stereo/src/stereosgbm.cpp`)
//! **bit-exactly** on int16 disparity maps (integer pipeline; goldens: `filter_speckles/*`, `validate_disparity/*`).
//!
//! ```text
//! filter_speckles(disp, new_val, max_size, max_diff):
//!     label the 4-connected regions of pixels != new_val whose neighbours differ by <= max_diff
//!     every region of <= max_size pixels is set to new_val
//!
//! validate_disparity(disp, cost, min_d, n_d, max_diff):          (per row; d in 1/16 px)
//!     x range [max(min_d + n_d, 0), W + min(min_d, 0))
//!     for x in range, d = disp[x] valid: x2 = x - round(d / 16); keep in disp2[x2] the d of least cost
//!     for x in range, d valid: x0 = x - floor(d / 16), x1 = x - ceil(d / 16)
//!         invalid if both disp2[x0] and disp2[x1] are valid and differ from d by more than 16·max_diff
//! ```
//!
//! The region walk is a depth-first flood fill with an explicit stack, as OpenCV's; since the 4-neighbour relation
//! `|a - b| <= max_diff` is symmetric, the regions (and so the result) do not depend on the visiting order.
//! Differences from OpenCV: empty images, a cost map of another size, and non-positive `number_of_disparities` are
//! errors here; pixels whose matching column would leave the row (impossible for maps made by block matching) are
//! skipped instead of reading outside the row.

use peregrine_kernels::{ImageView, ImageViewMut};

use crate::{Error, Result};

/// Removes small connected regions ("speckles") from an int16 disparity map, in place (OpenCV `filterSpeckles`).
///
/// Pixels equal to `new_val` are "invalid" and belong to no region. Two 4-neighbours belong to the same region when
/// neither is invalid and their values differ by at most `max_diff`. Every region of at most `max_speckle_size`
/// pixels is overwritten with `new_val`.
///
/// For StereoBM's 16× fixed-point maps OpenCV passes its `speckleRange` raw (1/16 px units); StereoSGBM passes
/// `16 · speckleRange`.
///
/// ```
/// use peregrine_kernels::Image;
/// use peregrine_stereo::postprocess::filter_speckles;
/// let mut d = Image::<i16>::from_vec(4, 1, vec![100, 100, 500, 100]).unwrap();
/// filter_speckles(&mut d.view_mut(), -16, 1, 16).unwrap();
/// assert_eq!(d.as_slice(), &[100, 100, -16, -16]); // the lone 500 and the lone 100 are speckles
/// ```
pub fn filter_speckles(
    disp: &mut ImageViewMut<'_, i16>,
    new_val: i16,
    max_speckle_size: usize,
    max_diff: i32,
) -> Result<()> {
    let (w, h) = disp.size();
    if w == 0 || h == 0 {
        return Err(peregrine_kernels::Error::EmptyImage { what: "filter_speckles", width: w, height: h }.into());
    }
    if max_diff < 0 {
        return Err(Error::InvalidParameter {
            what: "filter_speckles",
            name: "max_diff",
            value: max_diff.to_string(),
            reason: "must be non-negative",
        });
    }
    let n = w.checked_mul(h).ok_or_else(|| Error::InvalidParameter {
        what: "filter_speckles",
        name: "size",
        value: format!("{w}x{h}"),
        reason: "too many pixels",
    })?;
    // Copy to a packed buffer: the flood fill indexes neighbours freely.
    let mut img: Vec<i16> = Vec::with_capacity(n);
    for y in 0..h {
        img.extend_from_slice(disp.row(y));
    }
    // label 0 = none; `small[label]` is whether the region is a speckle.
    let mut labels = vec![0u32; n];
    let mut small: Vec<bool> = vec![false];
    let mut stack: Vec<usize> = Vec::new();
    let md = max_diff;
    let joins = |a: i16, b: i16| b != new_val && (i32::from(a) - i32::from(b)).abs() <= md;
    for i in 0..n {
        if img[i] == new_val {
            continue;
        }
        if labels[i] != 0 {
            if small[labels[i] as usize] {
                img[i] = new_val;
            }
            continue;
        }
        let label = small.len() as u32;
        labels[i] = label;
        let mut count = 0usize;
        stack.clear();
        stack.push(i);
        while let Some(p) = stack.pop() {
            count += 1;
            let v = img[p];
            let (px, py) = (p % w, p / w);
            // Same neighbour order as OpenCV (below, above, right, left); the order does not change the result.
            if py + 1 < h && labels[p + w] == 0 && joins(v, img[p + w]) {
                labels[p + w] = label;
                stack.push(p + w);
            }
            if py > 0 && labels[p - w] == 0 && joins(v, img[p - w]) {
                labels[p - w] = label;
                stack.push(p - w);
            }
            if px + 1 < w && labels[p + 1] == 0 && joins(v, img[p + 1]) {
                labels[p + 1] = label;
                stack.push(p + 1);
            }
            if px > 0 && labels[p - 1] == 0 && joins(v, img[p - 1]) {
                labels[p - 1] = label;
                stack.push(p - 1);
            }
        }
        let is_small = count <= max_speckle_size;
        small.push(is_small);
        if is_small {
            img[i] = new_val;
        }
    }
    for y in 0..h {
        disp.row_mut(y).copy_from_slice(&img[y * w..(y + 1) * w]);
    }
    Ok(())
}

/// Invalidates disparities that fail a left–right check built from the matching cost (OpenCV `validateDisparity`).
///
/// `disp` holds 16× fixed-point disparities (4 fractional bits), invalid value `(min_disparity − 1)·16`; `cost` the
/// matching cost of each pixel (StereoBM's SAD at the chosen disparity). For every row, each valid left pixel
/// "votes" into the right-image column it maps to; the vote of least cost wins (first one on ties). A left pixel is
/// invalidated when the right-image disparities at both its rounded-down and rounded-up matching columns are valid
/// and differ from its own by more than `disp12_max_diff` pixels. Runs in place.
///
/// ```
/// use peregrine_kernels::Image;
/// use peregrine_stereo::postprocess::validate_disparity;
/// let mut d = Image::<i16>::filled(40, 1, -16);
/// let c = Image::<i16>::filled(40, 1, 5);
/// validate_disparity(&mut d.view_mut(), c.view(), 0, 16, 1).unwrap();
/// assert!(d.as_slice().iter().all(|&v| v == -16));
/// ```
pub fn validate_disparity(
    disp: &mut ImageViewMut<'_, i16>,
    cost: ImageView<'_, i16>,
    min_disparity: i32,
    number_of_disparities: i32,
    disp12_max_diff: i32,
) -> Result<()> {
    const WHAT: &str = "validate_disparity";
    let (w, h) = disp.size();
    if w == 0 || h == 0 {
        return Err(peregrine_kernels::Error::EmptyImage { what: WHAT, width: w, height: h }.into());
    }
    if cost.size() != disp.size() {
        return Err(
            peregrine_kernels::Error::SizeMismatch { what: WHAT, expected: disp.size(), got: cost.size() }.into()
        );
    }
    if number_of_disparities <= 0 {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "number_of_disparities",
            value: number_of_disparities.to_string(),
            reason: "must be positive",
        });
    }
    let invalid = ((i64::from(min_disparity) - 1) * 16) as i16;
    for y in 0..h {
        let crow = cost.row(y);
        validate_disparity_impl(disp.row_mut(y), crow, invalid, min_disparity, number_of_disparities, disp12_max_diff);
    }
    Ok(())
}

/// One row of [`validate_disparity`]; `cost` may be `i16` (OpenCV CV_16S) or `i32` (CV_32S).
pub(crate) fn validate_disparity_impl<C: Copy + Into<i32>>(
    drow: &mut [i16],
    crow: &[C],
    invalid: i16,
    min_disparity: i32,
    number_of_disparities: i32,
    disp12_max_diff: i32,
) {
    let (min_d, max_d) = (i64::from(min_disparity), i64::from(min_disparity) + i64::from(number_of_disparities));
    let invalid = i64::from(invalid);
    let max_diff = i64::from(disp12_max_diff) * 16;
    let cols = drow.len() as i64;
    let x_lo = max_d.max(0);
    let x_hi = cols + min_d.min(0);
    let mut disp2 = vec![invalid; drow.len()];
    let mut disp2_cost = vec![i32::MAX; drow.len()];
    let mut x = x_lo;
    while x < x_hi {
        let d = i64::from(drow[x as usize]);
        let c: i32 = crow[x as usize].into();
        if d != invalid {
            let x2 = x - ((d + 8) >> 4);
            if (0..cols).contains(&x2) && disp2_cost[x2 as usize] > c {
                disp2_cost[x2 as usize] = c;
                disp2[x2 as usize] = d;
            }
        }
        x += 1;
    }
    // true when column xr has a valid right disparity that disagrees with d
    let disagrees = |xr: i64, d: i64| {
        (0..cols).contains(&xr) && disp2[xr as usize] > invalid && (disp2[xr as usize] - d).abs() > max_diff
    };
    let mut x = x_lo;
    while x < x_hi {
        let d = i64::from(drow[x as usize]);
        if d != invalid {
            let x0 = x - (d >> 4);
            let x1 = x - ((d + 15) >> 4);
            if disagrees(x0, d) && disagrees(x1, d) {
                drow[x as usize] = invalid as i16;
            }
        }
        x += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use peregrine_kernels::Image;

    #[test]
    fn speckles_removes_small_regions_only() {
        #[rustfmt::skip]
        let v = vec![
            10, 10, 10, 90,
            10, 10, 10, 90,
            50, 10, -1, 10,
        ];
        let mut d = Image::<i16>::from_vec(4, 3, v).unwrap();
        filter_speckles(&mut d.view_mut(), -1, 2, 5).unwrap();
        #[rustfmt::skip]
        let want = vec![
            10, 10, 10, -1,
            10, 10, 10, -1,
            -1, 10, -1, -1,
        ];
        assert_eq!(d.as_slice(), &want[..]);
    }

    #[test]
    fn speckles_bad_input() {
        let mut e = Image::<i16>::new(0, 3);
        assert!(filter_speckles(&mut e.view_mut(), 0, 1, 1).is_err());
        let mut d = Image::<i16>::new(3, 3);
        assert!(filter_speckles(&mut d.view_mut(), 0, 1, -1).is_err());
    }

    #[test]
    fn validate_bad_input() {
        let mut d = Image::<i16>::new(5, 3);
        let c = Image::<i16>::new(5, 4);
        assert!(validate_disparity(&mut d.view_mut(), c.view(), 0, 16, 1).is_err());
        let c = Image::<i16>::new(5, 3);
        assert!(validate_disparity(&mut d.view_mut(), c.view(), 0, 0, 1).is_err());
        let mut e = Image::<i16>::new(0, 0);
        assert!(validate_disparity(&mut e.view_mut(), Image::<i16>::new(0, 0).view(), 0, 16, 1).is_err());
    }

    #[test]
    fn validate_rejects_inconsistent_pixel() {
        // Row of 40: two left pixels map to right column 10 with different disparities; the cheaper wins.
        let inv = -16i16;
        let mut d = Image::<i16>::filled(40, 1, inv);
        let mut c = Image::<i16>::filled(40, 1, 100);
        d.row_mut(0)[20] = 10 * 16; // -> x2 = 10, cost 5
        c.row_mut(0)[20] = 5;
        d.row_mut(0)[25] = 15 * 16; // -> x2 = 10, cost 50: loses the vote, and 10 is inconsistent
        c.row_mut(0)[25] = 50;
        validate_disparity(&mut d.view_mut(), c.view(), 0, 16, 1).unwrap();
        assert_eq!(d.row(0)[20], 160);
        assert_eq!(d.row(0)[25], inv);
    }
}
