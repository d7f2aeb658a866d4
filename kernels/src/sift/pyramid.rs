//! The scale space: the 2× base image, the Gaussian pyramid and the difference-of-Gaussians pyramid.
//!
//! ```text
//! base      = GaussianBlur(resize_linear_2x(f32(img)), σ_d),   σ_d = sqrtf(max(σ² − 4·0.5², 0.01))  (f32 maths)
//! sig[0]    = σ;  sig[i] = sqrt((k^i σ)² − (k^(i−1) σ)²), k = 2^(1/L)                                (f64 maths)
//! g[o][0]   = o == 0 ? base : resize_nearest(g[o−1][L], (w/2, h/2))
//! g[o][i]   = GaussianBlur(g[o][i−1], sig[i])            f32, ksize = cvRound(8σ+1)|1, reflect-101
//! dog[o][i] = g[o][i+1] − g[o][i]                         i in 0..L+2, written by the blur of g[o][i+1]
//! ```
//! Matches `createInitialImage`, `buildGaussianPyramid` and `buildDoGPyramid` of OpenCV's `sift.dispatch.cpp`
//! (the float path, `DoG_TYPE_SHORT 0`). The linear 2× upscale reproduces `cv::resize(INTER_LINEAR)` on f32
//! input: pixel-centre mapping, weights 0.25/0.75, edge pixels clamped (all products are exact on 0..255 data, so
//! the base image equals OpenCV's bit for bit before the blur). The nearest downsample reproduces
//! `cv::resize(INTER_NEAREST)`: `sx = min(floor(x · (1 / (dw/sw))), sw − 1)` in f64, which is not always `2x`
//! when a side is odd.

use super::blur;
use super::pool::Pool;
use crate::error::Result;
use crate::image::{Image, ImageView};
use crate::par;

use rayon::prelude::*;
use std::mem::MaybeUninit;

/// `cv::resize(src, 2w×2h, INTER_LINEAR)` on f32 input converted from u8, into buffers from `pool`.
///
/// Destination column `d` reads source columns `k − 1, k` with weights 0.25, 0.75 when `d = 2k`, and `k, k + 1`
/// with 0.75, 0.25 when `d = 2k + 1` (pixel-centre mapping), the first and last column copying the edge pixel;
/// rows likewise, on the horizontally upscaled rows. Every product and sum is exact in f32 (multiples of 1/16
/// below 256), so the result equals OpenCV's whatever the order of operations.
pub(crate) fn upscale_linear_2x(src: ImageView<'_, u8>, pool: &Pool) -> Image<f32> {
    let (w, h) = src.size();
    let (dw, dh) = (w * 2, h * 2);
    let mut hrows = pool.take(dw * h);
    // SAFETY: `up_row` writes all of its `dw = 2w` outputs (asserted there).
    unsafe { fill_rows(&mut hrows, dw, h, |y, out| up_row(src.row(y), out)) };
    let mut dst = pool.take(dw * dh);
    // SAFETY: the closure writes every element: `out` (dw long) zipped with two rows of dw.
    let vpass = |y: usize, out: &mut [MaybeUninit<f32>]| {
        // Row y = 2k + 1 blends rows k, k + 1 with 0.75, 0.25; y = 2k blends k − 1, k with 0.25, 0.75; the first
        // and last rows copy the edge row (OpenCV's weights 1 and 0).
        let (k, odd) = (y / 2, y % 2 == 1);
        let row = |i: usize| &hrows[i * dw..(i + 1) * dw];
        let (a, b, f) = match (odd, k) {
            (false, 0) => (0, 0, 0.0),
            (true, k) if k + 1 >= h => (h - 1, h - 1, 0.0),
            (true, k) => (k, k + 1, 0.25),
            (false, k) => (k - 1, k, 0.75),
        };
        let g = 1.0 - f;
        for ((o, &p), &q) in out.iter_mut().zip(row(a)).zip(row(b)) {
            o.write(p * g + q * f);
        }
    };
    // SAFETY: see `vpass`.
    unsafe { fill_rows(&mut dst, dw, dh, vpass) };
    pool.give_vec(hrows);
    Image::from_vec(dw, dh, dst).expect("dw × dh elements")
}

/// One row of the horizontal 2× upscale (see [`upscale_linear_2x`]): `out.len() == 2·s.len()`.
fn up_row(s: &[u8], out: &mut [MaybeUninit<f32>]) {
    // Every element of `out` is written (fill_rows relies on it): the two edges and the 2·(len − 1) between.
    assert_eq!(out.len(), 2 * s.len());
    let n = out.len();
    out[0].write(s[0] as f32);
    out[n - 1].write(s[s.len() - 1] as f32);
    // Columns 2k − 1 and 2k from source columns k − 1 (a) and k (b).
    for (pair, ab) in out[1..n - 1].chunks_exact_mut(2).zip(s.windows(2)) {
        let (a, b) = (ab[0] as f32, ab[1] as f32);
        pair[0].write(a * 0.75 + b * 0.25);
        pair[1].write(a * 0.25 + b * 0.75);
    }
}

/// Sets `v` (empty, capacity ≥ `w·h`) to `w·h` elements by `f(y, row)` for each `w`-long row `y`; bands of rows
/// in parallel.
///
/// # Safety
/// `f` must write every element of the row it is given (else uninitialised floats become readable).
unsafe fn fill_rows(v: &mut Vec<f32>, w: usize, h: usize, f: impl Fn(usize, &mut [MaybeUninit<f32>]) + Sync) {
    let n = w * h;
    assert!(v.is_empty() && v.capacity() >= n);
    if n == 0 {
        return;
    }
    let spare = &mut v.spare_capacity_mut()[..n];
    let band = h.div_ceil(4 * par::threads()).max(8).min(h);
    spare.par_chunks_mut(band * w).enumerate().for_each(|(i, rows)| {
        for (j, row) in rows.chunks_exact_mut(w).enumerate() {
            f(i * band + j, row);
        }
    });
    // SAFETY: the first n elements were written: every row of every band by `f`, which writes all of its row
    // (this function's contract).
    unsafe { v.set_len(n) };
}

/// `cv::resize(src, (w/2, h/2), INTER_NEAREST)`, into a buffer from `pool`.
pub(crate) fn downsample_nearest(src: &Image<f32>, pool: &Pool) -> Result<Image<f32>> {
    let (w, h) = src.size();
    let (dw, dh) = (w / 2, h / 2);
    let ifx = 1.0 / (dw as f64 / w as f64);
    let ify = 1.0 / (dh as f64 / h as f64);
    let xs: Vec<usize> = (0..dw).map(|x| ((x as f64 * ifx).floor() as usize).min(w - 1)).collect();
    let mut data = pool.take(dw * dh);
    for y in 0..dh {
        let row = src.row(((y as f64 * ify).floor() as usize).min(h - 1));
        data.extend(xs.iter().map(|&x| row[x]));
    }
    Image::from_vec(dw, dh, data)
}

/// The per-layer incremental sigmas `sig[0..L+3]` of `buildGaussianPyramid`.
pub(crate) fn layer_sigmas(sigma: f64, layers: usize) -> Vec<f64> {
    let mut sig = vec![sigma; layers + 3];
    let k = 2f64.powf(1.0 / layers as f64);
    for (i, s) in sig.iter_mut().enumerate().skip(1) {
        let prev = k.powf((i - 1) as f64) * sigma;
        let total = prev * k;
        *s = (total * total - prev * prev).sqrt();
    }
    sig
}

/// The blurred base image of octave 0 (`createInitialImage` with `doubleImageSize`).
pub(crate) fn initial_image(src: ImageView<'_, u8>, sigma: f32, pool: &Pool) -> Result<Image<f32>> {
    // OpenCV computes this in f32: sqrtf(max(σ² − 0.5²·4, 0.01f)).
    let sig_diff = (sigma * sigma - 0.5 * 0.5 * 4.0).max(0.01).sqrt();
    let up = upscale_linear_2x(src, pool);
    let base = blur::blur(&up, sig_diff as f64, false, pool)?.0;
    pool.give([up]);
    Ok(base)
}

/// One octave: its `layers + 3` Gaussian images and, with `with_dog`, its `layers + 2` DoG images (each written by
/// the blur of its upper layer). The first image is `base` for octave 0, else the nearest downsample of layer
/// `layers` of the previous octave `prev`. Buffers come from `pool`.
pub(crate) fn octave(
    first: Octave0<'_>,
    layers: usize,
    sigma: f64,
    with_dog: bool,
    pool: &Pool,
) -> Result<OctaveImages> {
    let sig = layer_sigmas(sigma, layers);
    let mut g: Vec<Image<f32>> = Vec::with_capacity(layers + 3);
    let mut dog: Vec<Image<f32>> = Vec::with_capacity(if with_dog { layers + 2 } else { 0 });
    g.push(match first {
        Octave0::Base(b) => b,
        Octave0::Prev(prev) => downsample_nearest(&prev[layers], pool)?,
    });
    for &s in &sig[1..] {
        let (next, d) = blur::blur(g.last().expect("one image at least"), s, with_dog, pool)?;
        g.push(next);
        dog.extend(d);
    }
    Ok((g, dog))
}

/// An octave's Gaussian images and its DoG images.
pub(crate) type OctaveImages = (Vec<Image<f32>>, Vec<Image<f32>>);

/// Where an octave's first image comes from.
pub(crate) enum Octave0<'a> {
    /// The blurred 2× base (octave 0).
    Base(Image<f32>),
    /// The Gaussian images of the previous octave.
    Prev(&'a [Image<f32>]),
}

/// The Gaussian pyramid, `octaves × (layers + 3)` images, octave-major (no DoG: `compute` needs none).
pub(crate) fn gaussian_pyramid(
    base: Image<f32>,
    octaves: usize,
    layers: usize,
    sigma: f64,
    pool: &Pool,
) -> Result<Vec<Image<f32>>> {
    let mut pyr: Vec<Image<f32>> = Vec::with_capacity(octaves * (layers + 3));
    let mut first = Some(base);
    for o in 0..octaves {
        let (g, _) = match first.take() {
            Some(b) => octave(Octave0::Base(b), layers, sigma, false, pool)?,
            None => octave(Octave0::Prev(&pyr[(o - 1) * (layers + 3)..]), layers, sigma, false, pool)?,
        };
        pyr.extend(g);
    }
    Ok(pyr)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The upscale as a per-pixel table of (source a, source b, weight of b) in each direction, from OpenCV's
    /// pixel-centre rule `f = (d + 0.5)/2 − 0.5`, clamped at the edges (the form this file had before the pair
    /// loops).
    fn upscale_table(src: ImageView<'_, u8>) -> Image<f32> {
        let (w, h) = src.size();
        let taps = |d: usize, n: usize| -> (usize, usize, f32) {
            let f = (d as f64 + 0.5) * 0.5 - 0.5;
            let s = f.floor();
            let (frac, s) = ((f - s) as f32, s as i64);
            if s < 0 {
                (0, 0, 0.0)
            } else if s as usize >= n - 1 {
                (n - 1, n - 1, 0.0)
            } else {
                (s as usize, s as usize + 1, frac)
            }
        };
        let hrow = |y: usize| -> Vec<f32> {
            let s = src.row(y);
            (0..2 * w)
                .map(|d| {
                    let (a, b, f) = taps(d, w);
                    s[a] as f32 * (1.0 - f) + s[b] as f32 * f
                })
                .collect()
        };
        let rows: Vec<Vec<f32>> = (0..h).map(hrow).collect();
        Image::from_fn(2 * w, 2 * h, |x, y| {
            let (a, b, f) = taps(y, h);
            rows[a][x] * (1.0 - f) + rows[b][x] * f
        })
    }

    #[test]
    fn upscale_equals_the_tap_table() {
        // Tolerance: exact (every product and sum is exact in f32). The pool's buffers hold NaN from earlier use.
        let pool = Pool::default();
        for (w, h) in (1..=5).flat_map(|w| (1..=5).map(move |h| (w, h))).chain([(37, 3), (3, 41), (160, 120)]) {
            let src = Image::from_fn(w, h, |x, y| ((x * 73 + y * 151 + x * y) % 256) as u8);
            pool.give([Image::from_fn(2 * w, h, |_, _| f32::NAN), Image::from_fn(2 * w, 2 * h, |_, _| f32::NAN)]);
            let got = upscale_linear_2x(src.view(), &pool);
            assert_eq!(got.as_slice(), upscale_table(src.view()).as_slice(), "{w}x{h}");
        }
    }
}
