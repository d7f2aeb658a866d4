//! A small `resize_area` for the bench harness: makes a bench image of the requested size from the base photo.
//!
//! ```text
//! if dst is not larger than src on either axis:   box average (each dst pixel = area-weighted mean of the
//!                                                  src pixels its footprint covers, fractional edges weighted)
//! else:                                           bilinear with half-pixel centres, edges replicated
//! ```
//! This follows what `cv2.resize(..., interpolation=cv2.INTER_AREA)` does (area when shrinking, bilinear when
//! enlarging) but is **not** bit-exact with it: the comparison script passes images it resized itself with cv2, and
//! an image that already has the requested size is used as is, so exactness is not needed. Both passes are
//! separable, in f32, rounded half to even at the end.

use peregrine::Image;

/// Per-destination-index source taps `(index, weight)` for one axis.
fn area_taps(src: usize, dst: usize) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f64 / dst as f64;
    (0..dst)
        .map(|i| {
            let (a, b) = (i as f64 * scale, (i + 1) as f64 * scale);
            let mut taps = Vec::new();
            let mut s = a.floor() as usize;
            while (s as f64) < b && s < src {
                let lo = a.max(s as f64);
                let hi = b.min((s + 1) as f64);
                if hi > lo {
                    taps.push((s, ((hi - lo) / scale) as f32));
                }
                s += 1;
            }
            taps
        })
        .collect()
}

fn linear_taps(src: usize, dst: usize) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f64 / dst as f64;
    (0..dst)
        .map(|i| {
            let f = ((i as f64 + 0.5) * scale - 0.5).clamp(0.0, (src - 1) as f64);
            let s0 = f.floor() as usize;
            let s1 = (s0 + 1).min(src - 1);
            let t = (f - s0 as f64) as f32;
            if s1 == s0 {
                vec![(s0, 1.0)]
            } else {
                vec![(s0, 1.0 - t), (s1, t)]
            }
        })
        .collect()
}

/// Resizes a grey image to `width × height` (area when shrinking, bilinear when enlarging; see the module doc).
/// Returns a copy when the size already matches; an empty source or target gives an empty image.
#[must_use]
pub fn resize_area(src: &Image<u8>, width: usize, height: usize) -> Image<u8> {
    let (sw, sh) = src.size();
    if (sw, sh) == (width, height) {
        return src.clone();
    }
    if sw == 0 || sh == 0 || width == 0 || height == 0 {
        return Image::new(width, height);
    }
    let shrink = width <= sw && height <= sh;
    let taps = |s, d| {
        if shrink {
            area_taps(s, d)
        } else {
            linear_taps(s, d)
        }
    };
    let (tx, ty) = (taps(sw, width), taps(sh, height));
    // Horizontal pass into f32 rows, then vertical pass.
    let mut rows = vec![0f32; width * sh];
    for y in 0..sh {
        let r = src.row(y);
        for (x, t) in tx.iter().enumerate() {
            rows[y * width + x] = t.iter().map(|&(s, w)| f32::from(r[s]) * w).sum();
        }
    }
    Image::from_fn(width, height, |x, y| {
        let v: f32 = ty[y].iter().map(|&(s, w)| rows[s * width + x] * w).sum();
        v.round_ties_even().clamp(0.0, 255.0) as u8
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halving_averages_blocks() {
        let img = Image::from_fn(4, 2, |x, _| (x * 10) as u8);
        let r = resize_area(&img, 2, 1);
        assert_eq!(r.as_slice(), &[5, 25]);
    }

    #[test]
    fn fractional_shrink_keeps_constant_and_range() {
        let img = Image::filled(741, 500, 93u8);
        let r = resize_area(&img, 640, 480);
        assert!(r.as_slice().iter().all(|&v| v == 93));
        let ramp = Image::from_fn(7, 5, |x, y| (x * 30 + y) as u8);
        let r = resize_area(&ramp, 3, 2);
        assert_eq!(r.size(), (3, 2));
        assert!(r.as_slice().windows(2).take(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn enlarging_is_bilinear_and_same_size_is_a_copy() {
        let img = Image::from_vec(2, 1, vec![0u8, 100]).unwrap();
        let r = resize_area(&img, 4, 1);
        // Half-pixel centres: positions -0.25, 0.25, 0.75, 1.25 → clamped 0, 25, 75, 100.
        assert_eq!(r.as_slice(), &[0, 25, 75, 100]);
        assert_eq!(resize_area(&img, 2, 1), img);
        assert_eq!(resize_area(&img, 3, 0).size(), (3, 0));
    }
}
