//! Speckle removal as `cv::filterSpeckles` (16-bit): 4-connected regions of pixels whose neighbours differ by at
//! most `max_diff`, the invalid value excluded; regions of at most `max_size` pixels become invalid. Exact.
//!
//! ```text
//! for each unlabelled valid pixel (row-major): flood its region (stack, OpenCV's neighbour order), count it;
//!     count <= max_size → mark the region small; pixels of small regions take `new_val`
//! ```

use peregrine_kernels::Image;

pub(crate) fn filter_speckles(img: &mut Image<i16>, new_val: i16, max_size: usize, max_diff: i32) {
    let (w, h) = img.size();
    let n = w * h;
    let mut labels = vec![0u32; n];
    let mut small: Vec<bool> = vec![false];
    let mut stack: Vec<usize> = Vec::new();
    let data = img.as_mut_slice();
    for p0 in 0..n {
        if data[p0] == new_val {
            continue;
        }
        if labels[p0] != 0 {
            if small[labels[p0] as usize] {
                data[p0] = new_val;
            }
            continue;
        }
        let label = small.len() as u32;
        small.push(false);
        labels[p0] = label;
        let mut count = 0usize;
        stack.clear();
        stack.push(p0);
        while let Some(p) = stack.pop() {
            count += 1;
            let (x, y) = (p % w, p / w);
            let dp = data[p] as i32;
            let mut visit = |q: usize, stack: &mut Vec<usize>| {
                if labels[q] == 0 && data[q] != new_val && (dp - data[q] as i32).abs() <= max_diff {
                    labels[q] = label;
                    stack.push(q);
                }
            };
            if y + 1 < h {
                visit(p + w, &mut stack);
            }
            if y > 0 {
                visit(p - w, &mut stack);
            }
            if x + 1 < w {
                visit(p + 1, &mut stack);
            }
            if x > 0 {
                visit(p - 1, &mut stack);
            }
        }
        if count <= max_size {
            small[label as usize] = true;
            data[p0] = new_val;
        }
    }
}
