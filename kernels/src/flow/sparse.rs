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
use super::pyramid::Level;
use crate::border::Border;
use crate::image::ImageView;
use crate::par;
use crate::simd::SimdLevel;
use glam::Vec2;
use wide::{i16x16, u8x16};

/// Pixels per marked chunk.
const CHUNK: usize = 32;

/// Per-row bit masks of the chunks some window reads, `words` `u64` per row.
#[derive(Clone, Debug, Default)]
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

    /// The runs `[x0, x1)` (pixels, clipped to `w`) of marked chunks of row `y` (a run crossing a word boundary
    /// comes as two).
    fn runs(&self, y: usize, w: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let row = &self.bits[y * self.words..(y + 1) * self.words];
        let (mut k, mut cur) = (0, row.first().copied().unwrap_or(0));
        std::iter::from_fn(move || {
            while cur == 0 {
                k += 1;
                cur = *row.get(k)?;
            }
            let s = cur.trailing_zeros() as usize;
            let ones = (!(cur >> s)).trailing_zeros() as usize;
            cur = if s + ones >= 64 { 0 } else { cur & !((1u64 << (s + ones)) - 1) };
            Some(((64 * k + s) * CHUNK, ((64 * k + s + ones) * CHUNK).min(w)))
        })
    }
}

/// Computes the derivative of level `lv` (stored at `pad` inside its buffers) where the windows of `pts` read it,
/// from `src` when given (the caller's level-0 image, whose pixels the level holds only in part), else the level.
/// `marks` is scratch (kept by the caller so that rebuilding allocates nothing).
#[allow(clippy::too_many_arguments)]
pub(crate) fn scharr_for_points(
    lv: &mut Level,
    marks: &mut Marks,
    src: Option<ImageView<'_, u8>>,
    pad: (usize, usize),
    level: SimdLevel,
    pts: &[Vec2],
    l: usize,
    win: (usize, usize),
) {
    let (w, h, stride) = (lv.w, lv.h, lv.stride);
    marks.mark(pts, l, win, w, h);
    let (px, py) = pad;
    let Level { img, deriv, .. } = lv;
    let src = src.unwrap_or_else(|| ImageView::new(&img[py * stride + px..], w, h, stride).expect("level geometry"));
    let dst = &mut deriv[py * 2 * stride..(py + h) * 2 * stride];
    let marks = &*marks;
    par::row_bands(dst, 2 * stride, |rows, band| band_rows(src, level, marks, rows, band, 2 * stride, 2 * px));
}

fn band_rows(
    src: ImageView<'_, u8>,
    level: SimdLevel,
    marks: &Marks,
    rows: std::ops::Range<usize>,
    band: &mut [i16],
    dstride: usize,
    x_off: usize,
) {
    let (w, h) = src.size();
    for (i, y) in rows.enumerate() {
        let yi = y as isize;
        let r0 = src.row(Border::Reflect101.index(yi - 1, h).unwrap_or(0));
        let r1 = src.row(y);
        let r2 = src.row(Border::Reflect101.index(yi + 1, h).unwrap_or(0));
        for (x0, x1) in marks.runs(y, w) {
            let out = &mut band[i * dstride + x_off + 2 * x0..i * dstride + x_off + 2 * x1];
            segment(r0, r1, r2, x0, x1, level, out);
        }
    }
}

/// Scharr `(Ix, Iy)` of columns `x0..x1` of a row whose source rows above, at and below are `r0`, `r1`, `r2`
/// (full level rows), interleaved into `out`. Both passes run in registers (the vertical pass three times, at
/// columns x − 1, x, x + 1): a short segment's vertical results would otherwise be reloaded, misaligned, right
/// after being stored, which stalls on store forwarding.
pub(crate) fn segment(r0: &[u8], r1: &[u8], r2: &[u8], x0: usize, x1: usize, level: SimdLevel, out: &mut [i16]) {
    let w = r1.len();
    // Reflect-101 at the level's edges: column −1 reads column 1, column w reads w − 2 (a 1-wide level: column 0).
    let col = |c: isize| -> usize {
        if c < 0 {
            usize::from(w > 1)
        } else if c as usize >= w {
            w.saturating_sub(2)
        } else {
            c as usize
        }
    };
    let v0 = |c: usize| (i16::from(r0[c]) + i16::from(r2[c])) * 3 + i16::from(r1[c]) * 10;
    let v1 = |c: usize| i16::from(r2[c]) - i16::from(r0[c]);
    let scalar = |x: usize, o: &mut [i16]| {
        let (m, p) = (col(x as isize - 1), col(x as isize + 1));
        o[0] = v0(p) - v0(m);
        o[1] = (v1(m) + v1(p)) * 3 + v1(x) * 10;
    };
    let mut x = x0;
    if level == SimdLevel::Wide {
        if x == 0 && x < x1 {
            scalar(0, &mut out[..2]);
            x = 1;
        }
        let (c3, c10) = (i16x16::splat(3), i16x16::splat(10));
        // Columns x − 1 ..= x + 16 must lie inside the row.
        while x + 16 <= x1 && x + 17 <= w {
            let l = |r: &[u8], o: usize| i16x16::from(u8x16::from(&r[x + o - 1..x + o + 15]));
            let (am, bm, cm) = (l(r0, 0), l(r1, 0), l(r2, 0));
            let (ap, bp, cp) = (l(r0, 2), l(r1, 2), l(r2, 2));
            let ix = ((ap + cp) * c3 + bp * c10 - (am + cm) * c3 - bm * c10).to_array();
            let iy = ((cm - am + (cp - ap)) * c3 + (l(r2, 1) - l(r0, 1)) * c10).to_array();
            let o = &mut out[2 * (x - x0)..2 * (x - x0) + 32];
            for (k, o) in o.chunks_exact_mut(2).enumerate() {
                o[0] = ix[k];
                o[1] = iy[k];
            }
            x += 16;
        }
    }
    for x in x..x1 {
        scalar(x, &mut out[2 * (x - x0)..2 * (x - x0) + 2]);
    }
}
