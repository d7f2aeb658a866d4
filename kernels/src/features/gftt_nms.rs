//! Candidate collection of good-features-to-track: threshold, 3×3 dilate, local-maximum test, in one pass.
//!
//! ```text
//! t(v)      = v > thr ? v : 0                                (OpenCV threshold THRESH_TOZERO, thr in f32)
//! candidate = t(e[y][x]) != 0  &&  t(e[y][x]) >= t(e[y+i][x+j]) for the 8 neighbours  &&  mask[y][x] != 0
//!             for 1 <= y < h−1, 1 <= x < w−1                 (OpenCV skips the 1-px frame, so the dilate's
//!                                                              own border rule is never read)
//! ```
//! `t(v) >= max(neighbours)` is the same test as OpenCV's `eig == dilate(eig)`. The fast path thresholds each row
//! once in `f32x16` lanes, takes its horizontal 3-max once, compares the centre with the max of three such rows
//! (the 3×3 dilate, separable), and walks the bitmask; bands of rows run in parallel and are concatenated in raster order, so the list is the same for any
//! thread count. Candidates are `(value, y·w + x)`.

use crate::ImageView;
use rayon::prelude::*;
use wide::f32x16;

const L: usize = 16;

#[inline(always)]
fn thr_at(v: f32, thr: f32) -> f32 {
    if v > thr { v } else { 0.0 }
}

fn mask_ok(mask: Option<ImageView<'_, u8>>, x: usize, y: usize) -> bool {
    mask.is_none_or(|m| m.row(y)[x] != 0)
}

/// The oracle: plain loops, one pixel at a time.
pub(crate) fn candidates_scalar(e: ImageView<'_, f32>, mask: Option<ImageView<'_, u8>>, thr: f32) -> Vec<(f32, usize)> {
    let (w, h) = e.size();
    let mut out = Vec::new();
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let val = thr_at(e.row(y)[x], thr);
            if val == 0.0 || !mask_ok(mask, x, y) {
                continue;
            }
            let mut dil = val;
            for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    dil = dil.max(thr_at(e.row(yy)[xx], thr));
                }
            }
            if val == dil {
                out.push((val, y * w + x));
            }
        }
    }
    out
}

fn threshold_row(src: &[f32], dst: &mut [f32], thr: f32) {
    let t = f32x16::splat(thr);
    let zero = f32x16::splat(0.0);
    let mut x = 0;
    while x + L <= src.len() {
        let v = ld(src, x);
        st(dst, x, v.simd_gt(t).select(v, zero));
        x += L;
    }
    for x in x..src.len() {
        dst[x] = thr_at(src[x], thr);
    }
}

/// `h[x] = max(t[x − 1], t[x], t[x + 1])` for `1 <= x < w − 1` (the horizontal half of the 3×3 dilate; `t` holds
/// thresholded values, never NaN, so the NaN-blind `fast_max` is exact).
fn hmax_row(t: &[f32], h: &mut [f32]) {
    let w = t.len();
    let mut x = 1;
    while x + L < w {
        st(h, x, ld(t, x - 1).fast_max(ld(t, x)).fast_max(ld(t, x + 1)));
        x += L;
    }
    for x in x..w.saturating_sub(1) {
        h[x] = t[x - 1].max(t[x]).max(t[x + 1]);
    }
}

#[inline(always)]
fn ld(s: &[f32], i: usize) -> f32x16 {
    let a: [f32; L] = s[i..i + L].try_into().expect("16");
    f32x16::from(a)
}

#[inline(always)]
fn st(s: &mut [f32], i: usize, v: f32x16) {
    s[i..i + L].copy_from_slice(&v.to_array());
}

/// Candidates of rows `rows` (each within 1..h−1), fast path: the dilate is separable (a max of three
/// horizontal 3-maxima), each row's threshold and horizontal max computed once.
fn candidates_rows(
    e: ImageView<'_, f32>,
    mask: Option<ImageView<'_, u8>>,
    thr: f32,
    rows: std::ops::Range<usize>,
    out: &mut Vec<(f32, usize)>,
) {
    let w = e.width();
    let mut t = [vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]];
    let mut hm = [vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]];
    let zero = f32x16::splat(0.0);
    let push = |x: usize, y: usize, v: f32, out: &mut Vec<(f32, usize)>| {
        if mask_ok(mask, x, y) {
            out.push((v, y * w + x));
        }
    };
    for y in rows.clone() {
        // t[k], hm[k] hold thresholded row y − 1 + k and its horizontal max (computed per row when the band
        // starts, then rotated).
        if y == rows.start {
            for k in 0..3 {
                threshold_row(e.row(y - 1 + k), &mut t[k], thr);
                hmax_row(&t[k], &mut hm[k]);
            }
        } else {
            t.rotate_left(1);
            hm.rotate_left(1);
            threshold_row(e.row(y + 1), &mut t[2], thr);
            hmax_row(&t[2], &mut hm[2]);
        }
        let (t1, h0, h1, h2) = (&t[1], &hm[0], &hm[1], &hm[2]);
        let mut x = 1;
        while x + L < w {
            let c = ld(t1, x);
            let nz = c.simd_ne(zero).to_bitmask();
            if nz == 0 {
                x += L;
                continue;
            }
            let m = ld(h0, x).fast_max(ld(h1, x)).fast_max(ld(h2, x));
            let mut bits = c.simd_ge(m).to_bitmask() & nz;
            while bits != 0 {
                let j = bits.trailing_zeros() as usize;
                push(x + j, y, t1[x + j], out);
                bits &= bits - 1;
            }
            x += L;
        }
        for x in x..w - 1 {
            let val = t1[x];
            if val != 0.0 && val == h0[x].max(h1[x]).max(h2[x]) {
                push(x, y, val, out);
            }
        }
    }
}

/// The fast path: bands of rows in parallel, concatenated in raster order.
pub(crate) fn candidates_fast(e: ImageView<'_, f32>, mask: Option<ImageView<'_, u8>>, thr: f32) -> Vec<(f32, usize)> {
    let (w, h) = e.size();
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let inner = h - 2;
    let n = crate::par::threads();
    if n <= 1 || w * h < 64 * 1024 {
        let mut out = Vec::new();
        candidates_rows(e, mask, thr, 1..h - 1, &mut out);
        return out;
    }
    let band = inner.div_ceil(n * 4).max(8);
    let parts: Vec<Vec<(f32, usize)>> = (0..inner.div_ceil(band))
        .into_par_iter()
        .map(|b| {
            let mut out = Vec::new();
            candidates_rows(e, mask, thr, 1 + b * band..(1 + (b + 1) * band).min(h - 1), &mut out);
            out
        })
        .collect();
    parts.concat()
}
