//! 3×3 median of an int16 image with replicated borders (what `cv::medianBlur(disp, disp, 3)` does to the raw
//! SGBM disparity inside `StereoSGBM::compute`). Exact.
//!
//! ```text
//! out(x, y) = median{ in(clamp(x + i), clamp(y + j)) : i, j ∈ {−1, 0, 1} }
//! ```

use peregrine_kernels::Image;
use wide::i16x16;

use super::cost::{LANES, ld, st};

#[inline(always)]
fn sort2<T: Copy + MinMax>(a: &mut T, b: &mut T) {
    let lo = a.mn(*b);
    let hi = a.mx(*b);
    *a = lo;
    *b = hi;
}

trait MinMax {
    fn mn(self, o: Self) -> Self;
    fn mx(self, o: Self) -> Self;
}
impl MinMax for i16 {
    fn mn(self, o: Self) -> Self {
        self.min(o)
    }
    fn mx(self, o: Self) -> Self {
        self.max(o)
    }
}
impl MinMax for i16x16 {
    fn mn(self, o: Self) -> Self {
        self.min(o)
    }
    fn mx(self, o: Self) -> Self {
        self.max(o)
    }
}

/// Median of nine by the classic 19-exchange network (the value is the median whatever the network).
#[inline(always)]
fn med9<T: Copy + MinMax>(mut p: [T; 9]) -> T {
    const NET: [(usize, usize); 19] = [
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 1),
        (3, 4),
        (6, 7),
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 3),
        (5, 8),
        (4, 7),
        (3, 6),
        (1, 4),
        (2, 5),
        (4, 7),
        (4, 2),
        (6, 4),
        (4, 2),
    ];
    for (i, j) in NET {
        let (mut a, mut b) = (p[i], p[j]);
        sort2(&mut a, &mut b);
        p[i] = a;
        p[j] = b;
    }
    p[4]
}

/// 3×3 median with replicated borders.
pub(crate) fn median3(src: &Image<i16>) -> Image<i16> {
    let (w, h) = src.size();
    let mut out = Image::<i16>::new(w, h);
    // Rows padded by one replicated pixel on each side.
    let pad = |y: usize| -> Vec<i16> {
        let r = src.row(y);
        let mut v = Vec::with_capacity(w + 2);
        v.push(r[0]);
        v.extend_from_slice(r);
        v.push(r[w - 1]);
        v
    };
    let mut rows = [pad(0), pad(0), pad(1.min(h - 1))];
    for y in 0..h {
        if y > 0 {
            rows.rotate_left(1);
            rows[2] = pad((y + 1).min(h - 1));
        }
        let o = out.row_mut(y);
        let mut x = 0;
        while x + LANES <= w {
            let mut p = [i16x16::splat(0); 9];
            for (j, r) in rows.iter().enumerate() {
                for i in 0..3 {
                    p[j * 3 + i] = ld(r, x + i);
                }
            }
            st(o, x, med9(p));
            x += LANES;
        }
        for x in x..w {
            let mut p = [0i16; 9];
            for (j, r) in rows.iter().enumerate() {
                for i in 0..3 {
                    p[j * 3 + i] = r[x + i];
                }
            }
            o[x] = med9(p);
        }
    }
    out
}

#[cfg(test)]
pub(crate) fn median3_scalar(src: &Image<i16>) -> Image<i16> {
    let (w, h) = src.size();
    Image::from_fn(w, h, |x, y| {
        let mut v = Vec::with_capacity(9);
        for j in -1i64..=1 {
            for i in -1i64..=1 {
                let xx = (x as i64 + i).clamp(0, w as i64 - 1) as usize;
                let yy = (y as i64 + j).clamp(0, h as i64 - 1) as usize;
                v.push(src.row(yy)[xx]);
            }
        }
        v.sort_unstable();
        v[4]
    })
}
