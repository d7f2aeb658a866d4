//! Border handling shared by every filter.
//!
//! OpenCV names, with `abcdefgh` a row and `|` the image edge:
//!
//! | variant | left padding | OpenCV |
//! |---|---|---|
//! | [`Border::Reflect101`] | `dcb|abcd…` | `BORDER_REFLECT_101` (the default) |
//! | [`Border::Reflect`] | `cba|abcd…` | `BORDER_REFLECT` |
//! | [`Border::Replicate`] | `aaa|abcd…` | `BORDER_REPLICATE` |
//! | [`Border::Constant`] | `vvv|abcd…` | `BORDER_CONSTANT` with value `v` |
//!
//! Reflections are applied repeatedly when the padding is wider than the image, as OpenCV's `borderInterpolate`.

/// How a filter reads pixels outside the image.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Border {
    /// `gfedcb|abcdefgh|gfedcba`: mirror without repeating the edge pixel (OpenCV's default).
    #[default]
    Reflect101,
    /// `fedcba|abcdefgh|hgfedcb`: mirror repeating the edge pixel.
    Reflect,
    /// `aaaaaa|abcdefgh|hhhhhhh`: repeat the edge pixel.
    Replicate,
    /// `vvvvvv|abcdefgh|vvvvvvv`: a constant value (in the image's own units).
    Constant(f64),
}

impl Border {
    /// Maps a coordinate `p` (possibly outside `0..len`) to the index it reads, or `None` for a constant border.
    ///
    /// `len` must be at least 1.
    ///
    /// ```
    /// use peregrine_kernels::Border;
    /// assert_eq!(Border::Reflect101.index(-2, 5), Some(2));
    /// assert_eq!(Border::Reflect.index(-2, 5), Some(1));
    /// assert_eq!(Border::Replicate.index(7, 5), Some(4));
    /// assert_eq!(Border::Constant(0.0).index(7, 5), None);
    /// ```
    #[inline]
    pub fn index(self, p: isize, len: usize) -> Option<usize> {
        debug_assert!(len > 0);
        let n = len as isize;
        if (0..n).contains(&p) {
            return Some(p as usize);
        }
        match self {
            Border::Constant(_) => None,
            Border::Replicate => Some(p.clamp(0, n - 1) as usize),
            Border::Reflect | Border::Reflect101 => {
                if n == 1 {
                    return Some(0);
                }
                let delta = isize::from(matches!(self, Border::Reflect101));
                let mut p = p;
                loop {
                    if p < 0 {
                        p = -p - 1 + delta;
                    } else if p >= n {
                        p = n - 1 - (p - n) - delta;
                    } else {
                        return Some(p as usize);
                    }
                }
            }
        }
    }

    /// The constant value for [`Border::Constant`], 0 otherwise.
    pub fn value(self) -> f64 {
        match self {
            Border::Constant(v) => v,
            _ => 0.0,
        }
    }

    /// Builds the index table for a padded line: entry `i` is the source index of padded position `i - pad_lo`,
    /// or `None` where a constant border applies.
    pub fn table(self, len: usize, pad_lo: usize, pad_hi: usize) -> Vec<Option<usize>> {
        (0..len + pad_lo + pad_hi).map(|i| self.index(i as isize - pad_lo as isize, len)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_opencv_border_interpolate() {
        // Values from cv2.borderInterpolate(p, 5, mode) for p in -7..12.
        let r101: Vec<_> = (-7..12).map(|p| Border::Reflect101.index(p, 5).unwrap()).collect();
        assert_eq!(r101, [1, 2, 3, 4, 3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1, 0, 1, 2, 3]);
        let r: Vec<_> = (-7..12).map(|p| Border::Reflect.index(p, 5).unwrap()).collect();
        assert_eq!(r, [3, 4, 4, 3, 2, 1, 0, 0, 1, 2, 3, 4, 4, 3, 2, 1, 0, 0, 1]);
        assert_eq!(Border::Reflect101.index(-3, 1), Some(0));
        assert_eq!(Border::Replicate.index(-3, 4), Some(0));
    }
}
