//! Scharr derivatives computed only where the LK windows of known points will read them.
//!
//! ```text
//! for each level L, for each point p:  corner = floor(p / 2^L − halfwin)       (the same f32 steps as lk.rs)
//!     mark rows corner.y ..= corner.y + win.h and the 32-pixel chunks holding columns corner.x ..= corner.x + win.w
//! for each marked row, for each run of marked chunks [x0, x1):
//!     vertical Scharr pass on columns x0−1 ..= x1 (reflect-101 at the level's edges), horizontal pass → (Ix, Iy)
//! ```
//!
//! `calc_optical_flow_pyr_lk` given two images builds the previous frame's pyramid this way: the window loops read
//! the derivative of pixels `corner ..= corner + win` only (the wider vector loads mask the lanes past the window),
//! and the values written are those of the whole-level pass (the same integer formulas, see `pyramid.rs`), so the
//! tracking results are identical. Derivatives outside the marked chunks are not computed (they may hold values of
//! an earlier frame); such a pyramid never leaves `lk.rs`. On the bench (500 GFTT points, 21 × 21, 4 levels) this
//! computes 16 % of level 0 at 1920 × 1080 (56 % at 640 × 480) and 35–100 % of the smaller levels.

use super::lk::level_point;
use super::pyramid::{Level, horizontal_fast, horizontal_scalar, vertical_fast, vertical_scalar};
use crate::border::Border;
use crate::image::ImageView;
use crate::par;
use crate::simd::SimdLevel;
use glam::Vec2;
use std::cell::RefCell;

/// Pixels per marked chunk.
const CHUNK: usize = 32;

/// Per-row bit masks of the chunks some window reads, `words` `u64` per row.
#[derive(Default)]
pub(crate) struct Marks {
    words: usize,
    bits: Vec<u64>,
}

impl Marks {
    /// Marks every chunk the windows of `pts` read at level `l` of a `w × h` level.
    fn mark(&mut self, pts: &[Vec2], l: usize, win: (usize, usize), w: usize, h: usize) {
        self.words = w.div_ceil(CHUNK).div_ceil(64);
        self.bits.clear();
        self.bits.resize(self.words * h, 0);
        let half = Vec2::new((win.0 - 1) as f32 * 0.5, (win.1 - 1) as f32 * 0.5);
        let (w, h) = (w as i64, h as i64);
        for &pt in pts {
            let p = level_point(pt, l) - half;
            let (cx, cy) = (i64::from(p.x.floor() as i32), i64::from(p.y.floor() as i32));
            let (x0, x1) = (cx.max(0), (cx + win.0 as i64 + 1).min(w));
            let (y0, y1) = (cy.max(0), (cy + win.1 as i64 + 1).min(h));
            if x0 >= x1 || y0 >= y1 {
                continue;
            }
            let (c0, c1) = (x0 as usize / CHUNK, (x1 as usize - 1) / CHUNK);
            for k in c0 / 64..=c1 / 64 {
                // Bits c0 ..= c1 that fall in word k.
                let (lo, hi) = (c0.max(64 * k) - 64 * k, c1.min(64 * k + 63) - 64 * k);
                let m = (u64::MAX >> (63 - hi)) & (u64::MAX << lo);
                for y in y0 as usize..y1 as usize {
                    self.bits[y * self.words + k] |= m;
                }
            }
        }
    }

    /// The runs `[x0, x1)` (pixels, clipped to `w`) of marked chunks of row `y`.
    fn runs(&self, y: usize, w: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let row = &self.bits[y * self.words..(y + 1) * self.words];
        let chunks = w.div_ceil(CHUNK);
        let on = move |c: usize| c < chunks && row[c / 64] >> (c % 64) & 1 == 1;
        let mut c = 0;
        std::iter::from_fn(move || {
            while c < chunks && !on(c) {
                c += 1;
            }
            if c >= chunks {
                return None;
            }
            let start = c;
            while on(c) {
                c += 1;
            }
            Some((start * CHUNK, (c * CHUNK).min(w)))
        })
    }
}

thread_local! {
    /// Chunk marks and the two vertical-pass rows, kept per thread so that repeated calls allocate nothing.
    static MARKS: RefCell<Marks> = RefCell::new(Marks::default());
    static ROWS: RefCell<(Vec<i16>, Vec<i16>)> = RefCell::new(Default::default());
}

/// Computes the derivative of level `lv` (stored at `pad` inside its buffers) where the windows of `pts` read it,
/// from `src` when given (the caller's level-0 image, whose pixels the level holds only in part), else the level.
pub(crate) fn scharr_for_points(
    lv: &mut Level,
    src: Option<ImageView<'_, u8>>,
    pad: (usize, usize),
    level: SimdLevel,
    pts: &[Vec2],
    l: usize,
    win: (usize, usize),
) {
    let run = |marks: &mut Marks, lv: &mut Level| {
        let (w, h, stride) = (lv.w, lv.h, lv.stride);
        marks.mark(pts, l, win, w, h);
        let (px, py) = pad;
        let Level { img, deriv, .. } = lv;
        let src =
            src.unwrap_or_else(|| ImageView::new(&img[py * stride + px..], w, h, stride).expect("level geometry"));
        let dst = &mut deriv[py * 2 * stride..(py + h) * 2 * stride];
        let marks = &*marks;
        par::row_bands(dst, 2 * stride, |rows, band| {
            ROWS.with(|c| match c.try_borrow_mut() {
                Ok(mut t) => {
                    let (t0, t1) = &mut *t;
                    band_rows(src, level, marks, rows.clone(), band, 2 * stride, 2 * px, t0, t1);
                }
                Err(_) => band_rows(
                    src,
                    level,
                    marks,
                    rows.clone(),
                    band,
                    2 * stride,
                    2 * px,
                    &mut Vec::new(),
                    &mut Vec::new(),
                ),
            })
        });
    };
    MARKS.with(|c| match c.try_borrow_mut() {
        Ok(mut m) => run(&mut m, lv),
        Err(_) => run(&mut Marks::default(), lv),
    });
}

#[allow(clippy::too_many_arguments)]
fn band_rows(
    src: ImageView<'_, u8>,
    level: SimdLevel,
    marks: &Marks,
    rows: std::ops::Range<usize>,
    band: &mut [i16],
    dstride: usize,
    x_off: usize,
    t0: &mut Vec<i16>,
    t1: &mut Vec<i16>,
) {
    let (w, h) = src.size();
    for (i, y) in rows.enumerate() {
        let yi = y as isize;
        let r0 = src.row(Border::Reflect101.index(yi - 1, h).unwrap_or(0));
        let r1 = src.row(y);
        let r2 = src.row(Border::Reflect101.index(yi + 1, h).unwrap_or(0));
        for (x0, x1) in marks.runs(y, w) {
            let out = &mut band[i * dstride + x_off + 2 * x0..i * dstride + x_off + 2 * x1];
            segment(r0, r1, r2, x0, x1, level, t0, t1, out);
        }
    }
}

/// Scharr `(Ix, Iy)` of columns `x0..x1` of a row whose source rows above, at and below are `r0`, `r1`, `r2`
/// (full level rows), interleaved into `out`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn segment(
    r0: &[u8],
    r1: &[u8],
    r2: &[u8],
    x0: usize,
    x1: usize,
    level: SimdLevel,
    t0: &mut Vec<i16>,
    t1: &mut Vec<i16>,
    out: &mut [i16],
) {
    let w = r1.len();
    // t[k] holds the vertical pass of column x0 − 1 + k, k = 0 ..= x1 − x0 + 1.
    let n = x1 - x0 + 2;
    t0.clear();
    t0.resize(n, 0);
    t1.clear();
    t1.resize(n, 0);
    let (lo, hi) = (x0.saturating_sub(1), (x1 + 1).min(w));
    let k0 = lo + 1 - x0;
    let (a, b) = (&mut t0[k0..k0 + hi - lo], &mut t1[k0..k0 + hi - lo]);
    match level {
        SimdLevel::Scalar => vertical_scalar(&r0[lo..hi], &r1[lo..hi], &r2[lo..hi], a, b),
        SimdLevel::Wide => vertical_fast(&r0[lo..hi], &r1[lo..hi], &r2[lo..hi], a, b),
    }
    // Reflect-101 at the level's edges: column −1 reads column 1, column w reads w − 2 (a 1-wide level: column 0).
    if x0 == 0 {
        let s = if w > 1 { 2 } else { 1 };
        (t0[0], t1[0]) = (t0[s], t1[s]);
    }
    if x1 == w {
        let s = if w > 1 { n - 3 } else { n - 2 };
        (t0[n - 1], t1[n - 1]) = (t0[s], t1[s]);
    }
    match level {
        SimdLevel::Scalar => horizontal_scalar(t0, t1, out),
        SimdLevel::Wide => horizontal_fast(t0, t1, out),
    }
}
