//! Candidate collection of good-features-to-track: threshold, 3×3 dilate, local-maximum test, in one pass.
//!
//! ```text
//! t(v)      = v > thr ? v : 0                                (OpenCV threshold THRESH_TOZERO, thr in f32)
//! candidate = t(e[y][x]) != 0  &&  t(e[y][x]) >= t(e[y+i][x+j]) for the 8 neighbours  &&  mask[y][x] != 0
//!             for 1 <= y < h−1, 1 <= x < w−1                 (OpenCV skips the 1-px frame, so the dilate's
//!                                                              own border rule is never read)
//! ```
//! `t(v) >= max(neighbours)` is the same test as OpenCV's `eig == dilate(eig)`. The fast path thresholds three
//! rows at a time in `f32x8` lanes, compares the centre with the lane-wise max of its neighbours, and walks the
//! bitmask; bands of rows run in parallel and are concatenated in raster order, so the list is the same for any
//! thread count. Candidates are `(value, y·w + x)`.

use crate::ImageView;
use rayon::prelude::*;
use wide::f32x8;

const L: usize = 8;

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
    let t = f32x8::splat(thr);
    let zero = f32x8::splat(0.0);
    let mut x = 0;
    while x + L <= src.len() {
        let a: [f32; L] = src[x..x + L].try_into().expect("8");
        let v = f32x8::from(a);
        dst[x..x + L].copy_from_slice(&v.simd_gt(t).select(v, zero).to_array());
        x += L;
    }
    for x in x..src.len() {
        dst[x] = thr_at(src[x], thr);
    }
}

#[inline(always)]
fn ld(s: &[f32], i: usize) -> f32x8 {
    let a: [f32; L] = s[i..i + L].try_into().expect("8");
    f32x8::from(a)
}

/// Candidates of rows `rows` (each within 1..h−1), fast path.
fn candidates_rows(
    e: ImageView<'_, f32>,
    mask: Option<ImageView<'_, u8>>,
    thr: f32,
    rows: std::ops::Range<usize>,
    out: &mut Vec<(f32, usize)>,
) {
    let w = e.width();
    let mut t = [vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]];
    let zero = f32x8::splat(0.0);
    let push = |x: usize, y: usize, v: f32, out: &mut Vec<(f32, usize)>| {
        if mask_ok(mask, x, y) {
            out.push((v, y * w + x));
        }
    };
    for y in rows.clone() {
        // t[k] holds thresholded row y − 1 + k (recomputed per row when the band starts, then rotated).
        if y == rows.start {
            for k in 0..3 {
                threshold_row(e.row(y - 1 + k), &mut t[k], thr);
            }
        } else {
            t.rotate_left(1);
            threshold_row(e.row(y + 1), &mut t[2], thr);
        }
        let (t0, t1, t2) = (&t[0], &t[1], &t[2]);
        let mut x = 1;
        while x + L < w {
            let c = ld(t1, x);
            let nz = c.simd_ne(zero).to_bitmask();
            if nz == 0 {
                x += L;
                continue;
            }
            // Thresholded values are never NaN (`NaN > thr` is false), so the NaN-blind max is exact here.
            let m = ld(t0, x - 1)
                .fast_max(ld(t0, x))
                .fast_max(ld(t0, x + 1))
                .fast_max(ld(t1, x - 1))
                .fast_max(ld(t1, x + 1))
                .fast_max(ld(t2, x - 1))
                .fast_max(ld(t2, x))
                .fast_max(ld(t2, x + 1));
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
            if val == 0.0 {
                continue;
            }
            let mut dil = val;
            for row in [t0, t1, t2] {
                dil = dil.max(row[x - 1]).max(row[x]).max(row[x + 1]);
            }
            if val == dil {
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
