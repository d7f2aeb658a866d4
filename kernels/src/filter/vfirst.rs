//! The vertical-first band driver of the exact integer filters, and the output builder that skips zeroing.
//!
//! ```text
//! for each output row y (bands from par::row_bands):
//!     lines[j] = source row border.index(y + j − ay, h)   (a row of cval when the border is constant), j < ky
//!     tmp[lo + x] = vpass(lines)[x]                         x < w      (read straight from the source rows)
//!     tmp[i] = tmp[lo + border.index(i − lo, w)]           the lo + hi border columns (`vconst` where constant)
//!     out[y] = hpass(tmp)                                   written once into the uninitialised output
//! ```
//!
//! For integer arithmetic the vertical-then-horizontal order gives exactly the sum of OpenCV's
//! horizontal-then-vertical order (the double sum is the same set of exact products), so callers that keep all
//! partial sums inside their lane type stay bit-exact. Compared with the row-first [`super::engine`] it reads each
//! source row in place (no padded copy), keeps one row of intermediates in L1 and writes each output row once.
//! A constant border column in the vertical domain is the vertical pass of an all-`cval` column (`vconst`).
//! [`run_pairs`] is the same driver two rows a step (the second vertical pass reuses the first one's shared lines).

use crate::border::Border;
use crate::image::{Image, ImageView, Pixel};
use crate::par;
use std::mem::MaybeUninit;

/// Builds a `width × height` image row by row: `row(scratch, y, buf)` must fill all of `buf` (`width` elements)
/// with output row `y`. The output is never zero-filled: each row is copied once from `buf` into the image.
#[cfg(test)] // the filters write rows in place through build_rows_uninit; the tests keep this as its reference
pub(crate) fn build_rows<U, P, F>(width: usize, height: usize, row: F) -> Image<U>
where
    U: Pixel,
    P: Default,
    F: Fn(&mut P, usize, &mut [U]) + Sync + Send,
{
    build_rows_uninit(width, height, |st: &mut (P, Vec<U>), y, out: &mut [MaybeUninit<U>]| {
        st.1.resize(width, U::default());
        row(&mut st.0, y, &mut st.1);
        for (d, &s) in out.iter_mut().zip(&st.1) {
            *d = MaybeUninit::new(s);
        }
    })
}

/// Like `build_rows` (the tests' reference), but `row(scratch, y, out)` writes every element of the uninitialised output row `out` itself.
pub(crate) fn build_rows_uninit<U, P, F>(width: usize, height: usize, row: F) -> Image<U>
where
    U: Pixel,
    P: Default,
    F: Fn(&mut P, usize, &mut [MaybeUninit<U>]) + Sync + Send,
{
    let n = width * height;
    let mut v: Vec<U> = Vec::with_capacity(n);
    par::row_bands(&mut v.spare_capacity_mut()[..n], width, |rows, band| {
        let mut scratch = P::default();
        for (i, y) in rows.enumerate() {
            row(&mut scratch, y, &mut band[i * width..(i + 1) * width]);
        }
    });
    if n > 0 {
        // SAFETY: `row_bands` calls the closure once for every row 0..height (each band is
        // `band.len() / width` whole rows; checked by `par::tests::bands_cover_every_row_once`), and `row` writes
        // every element of each of its rows (the callers' contract, checked by their tests against the oracles),
        // so the first `n` elements of `v` are initialised.
        unsafe { v.set_len(n) };
    }
    Image::from_vec(width, height, v).expect("buffer holds width × height elements")
}

/// Writes `vals` into `out[x..x + N]`.
#[inline(always)]
pub(crate) fn put<U: Copy, const N: usize>(out: &mut [MaybeUninit<U>], x: usize, vals: [U; N]) {
    for (d, v) in out[x..x + N].iter_mut().zip(vals) {
        *d = MaybeUninit::new(v);
    }
}

/// Runs a vertical-first separable filter over `src` (non-empty).
///
/// * `ky_len`: vertical kernel length, anchor `ky_len / 2`; `lo`, `hi`: horizontal kernel reach left and right.
/// * `cval`: the source value of a constant border; `vconst`: the vertical pass of an all-`cval` column.
/// * `vpass(lines, out)`: `out[x]` (`out.len() == w`) from the `ky_len` source lines (each `w` long).
/// * `hpass(tmp, out)`: writes every `out[x]` from `tmp[x..x + lo + hi + 1]` (`tmp.len() == w + lo + hi`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<S, B, U, V, H>(
    src: ImageView<'_, S>,
    ky_len: usize,
    lo: usize,
    hi: usize,
    border: Border,
    cval: S,
    vconst: B,
    vpass: V,
    hpass: H,
) -> Image<U>
where
    S: Pixel,
    B: Copy + Default + Send + Sync,
    U: Pixel,
    V: Fn(&[&[S]], &mut [B]) + Sync + Send,
    H: Fn(&[B], &mut [MaybeUninit<U>]) + Sync + Send,
{
    let (w, h) = src.size();
    let anchor = (ky_len / 2) as isize;
    let crow = vec![cval; w];
    let crow = &crow[..];
    build_rows_uninit(w, h, |st: &mut (Vec<B>, Vec<&[S]>), y, out: &mut [MaybeUninit<U>]| {
        let (tmp, lines) = st;
        tmp.resize(w + lo + hi, B::default());
        lines.clear();
        lines.extend((0..ky_len).map(|j| {
            let p = y as isize + j as isize - anchor;
            border.index(p, h).map_or(crow, |r| src.row(r))
        }));
        vpass(lines, &mut tmp[lo..lo + w]);
        border_cols(tmp, w, lo, hi, border, vconst);
        hpass(tmp, out);
    })
}

/// Fills the `lo` + `hi` border columns of a vertical-pass row `tmp` (`tmp.len() == w + lo + hi`).
#[inline(always)]
fn border_cols<B: Copy>(tmp: &mut [B], w: usize, lo: usize, hi: usize, border: Border, vconst: B) {
    for i in 0..lo {
        tmp[i] = border.index(i as isize - lo as isize, w).map_or(vconst, |s| tmp[lo + s]);
    }
    for i in 0..hi {
        tmp[lo + w + i] = border.index((w + i) as isize, w).map_or(vconst, |s| tmp[lo + s]);
    }
}

/// Two output rows a step, each pair from the source lines directly: `pair(lines, out0, out1)` writes every
/// element of `out0` from `lines[..ky_len]` and, when `out1` is given, of `out1` from `lines[1..]` (the last row of
/// an odd band comes alone, `lines` then holds `ky_len` lines). The pair shares the loads of its common lines.
pub(crate) fn run_pairs<S, U, F>(src: ImageView<'_, S>, ky_len: usize, border: Border, cval: S, pair: F) -> Image<U>
where
    S: Pixel,
    U: Pixel,
    F: Fn(&[&[S]], &mut [MaybeUninit<U>], Option<&mut [MaybeUninit<U>]>) + Sync + Send,
{
    let (w, h) = src.size();
    let anchor = (ky_len / 2) as isize;
    let crow = vec![cval; w];
    let crow = &crow[..];
    let line = |p: isize| border.index(p, h).map_or(crow, |r| src.row(r));
    let n = w * h;
    let mut v: Vec<U> = Vec::with_capacity(n);
    par::row_bands(&mut v.spare_capacity_mut()[..n], w, |rows, band| {
        let mut lines: Vec<&[S]> = Vec::with_capacity(ky_len + 1);
        let y0 = rows.start;
        for y in rows.clone().step_by(2) {
            let two = y + 1 < rows.end;
            lines.clear();
            lines.extend((0..ky_len + usize::from(two)).map(|j| line(y as isize + j as isize - anchor)));
            let r = (y - y0) * w;
            let (o0, o1) = band[r..].split_at_mut(w);
            pair(&lines, o0, two.then(|| &mut o1[..w]));
        }
    });
    if n > 0 {
        // SAFETY: as in `build_rows_uninit`: `row_bands` hands out every row 0..height once, the loop above visits
        // every row of its band (pairs `y`, `y + 1`, the last row alone when the band is odd), and `pair` writes
        // every element of each row it is given (the callers' contract, checked by their tests against the oracles).
        unsafe { v.set_len(n) };
    }
    Image::from_vec(w, h, v).expect("buffer holds width × height elements")
}

/// Like [`run`], two output rows a step so that their vertical passes share source loads: the two-pass form of
/// [`run_pairs`], kept for cache-resident images (see `deriv_vf::ONE_PASS_MIN_PIXELS`; as a `run_pairs` closure
/// with per-band scratch it measured 7 % slower on the 640×480 Scharr).
///
/// * `vpass2(lines, out0, out1)`: from the `ky_len + 1` source lines, `out0[x]` from `lines[..ky_len]` and, when
///   `out1` is given, `out1[x]` from `lines[1..]` (the last row of an odd band comes alone, `lines` then holds
///   `ky_len` lines).
/// * `hpass` as in [`run`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_pairs_two_pass<S, B, U, V, H>(
    src: ImageView<'_, S>,
    ky_len: usize,
    lo: usize,
    hi: usize,
    border: Border,
    cval: S,
    vconst: B,
    vpass2: V,
    hpass: H,
) -> Image<U>
where
    S: Pixel,
    B: Copy + Default + Send + Sync,
    U: Pixel,
    V: Fn(&[&[S]], &mut [B], Option<&mut [B]>) + Sync + Send,
    H: Fn(&[B], &mut [MaybeUninit<U>]) + Sync + Send,
{
    let (w, h) = src.size();
    let anchor = (ky_len / 2) as isize;
    let crow = vec![cval; w];
    let crow = &crow[..];
    let line = |p: isize| border.index(p, h).map_or(crow, |r| src.row(r));
    let n = w * h;
    let mut v: Vec<U> = Vec::with_capacity(n);
    par::row_bands(&mut v.spare_capacity_mut()[..n], w, |rows, band| {
        let mut t0 = vec![B::default(); w + lo + hi];
        let mut t1 = vec![B::default(); w + lo + hi];
        let mut lines: Vec<&[S]> = Vec::with_capacity(ky_len + 1);
        let y0 = rows.start;
        for y in rows.clone().step_by(2) {
            let two = y + 1 < rows.end;
            lines.clear();
            lines.extend((0..ky_len + usize::from(two)).map(|j| line(y as isize + j as isize - anchor)));
            let (a, b) = (&mut t0[lo..lo + w], &mut t1[lo..lo + w]);
            vpass2(&lines, a, two.then_some(b));
            let r = (y - y0) * w;
            border_cols(&mut t0, w, lo, hi, border, vconst);
            hpass(&t0, &mut band[r..r + w]);
            if two {
                border_cols(&mut t1, w, lo, hi, border, vconst);
                hpass(&t1, &mut band[r + w..r + 2 * w]);
            }
        }
    });
    if n > 0 {
        // SAFETY: as in `build_rows_uninit`: `row_bands` hands out every row 0..height once, the loop above visits
        // every row of its band (pairs `y`, `y + 1`, the last row alone when the band is odd), and `hpass` writes
        // every element of each row it is given (the callers' contract, checked by their tests against the oracles).
        unsafe { v.set_len(n) };
    }
    Image::from_vec(w, h, v).expect("buffer holds width × height elements")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn build_rows_fills_every_row_for_any_thread_count() {
        // Tolerance: exact (each element is its own coordinate).
        for (w, h) in [(0, 0), (1, 1), (7, 3), (300, 257)] {
            let f = |_: &mut (), y: usize, buf: &mut [f64]| {
                for (x, v) in buf.iter_mut().enumerate() {
                    *v = (y * 1000 + x) as f64;
                }
            };
            let want = Image::from_fn(w, h, |x, y| (y * 1000 + x) as f64);
            for t in [1, 3] {
                let got = par::with_threads(t, || build_rows(w, h, f));
                assert_eq!(got.as_slice(), want.as_slice(), "{w}x{h} threads {t}");
            }
        }
    }

    #[test]
    fn run_is_a_box_sum_with_every_border() {
        // Tolerance: exact. A 3×3 sum through the driver equals the sum over border-indexed pixels.
        let img = Image::from_fn(5, 4, |x, y| (x * 7 + y * 3) as i16);
        for b in [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(9.0)] {
            let got = run(
                img.view(),
                3,
                1,
                1,
                b,
                9,
                27,
                |l: &[&[i16]], o: &mut [i16]| {
                    for (x, v) in o.iter_mut().enumerate() {
                        *v = l[0][x] + l[1][x] + l[2][x];
                    }
                },
                |t: &[i16], o: &mut [MaybeUninit<i16>]| {
                    for (x, v) in o.iter_mut().enumerate() {
                        *v = MaybeUninit::new(t[x] + t[x + 1] + t[x + 2]);
                    }
                },
            );
            for y in 0..4 {
                for x in 0..5 {
                    let mut s = 0;
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            s += match (b.index(y + dy, 4), b.index(x + dx, 5)) {
                                (Some(r), Some(c)) => img.row(r)[c],
                                _ => 9,
                            };
                        }
                    }
                    assert_eq!(got.row(y as usize)[x as usize], s, "{b:?} ({x},{y})");
                }
            }
        }
    }
}
