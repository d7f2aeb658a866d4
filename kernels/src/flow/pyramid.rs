//! The optical-flow pyramid: padded image levels and their interleaved Scharr derivatives, as OpenCV's
//! `buildOpticalFlowPyramid(img, winSize, maxLevel, withDerivatives=true, BORDER_REFLECT_101, BORDER_CONSTANT)`.
//!
//! ```text
//! level 0 = img;  level L+1 = pyr_down(level L)                         (reflect-101 inside each level)
//! stop after level L when ((w+1)/2 <= win.w) or ((h+1)/2 <= win.h), or at max_level
//! every level is stored inside a buffer padded by win on each side: image padding = reflect-101 of the level,
//! derivative padding = 0
//! deriv(x, y) = (Ix, Iy) as i16, Ix = [3,10,3]ᵀ ⊗ [−1,0,1], Iy = [−1,0,1]ᵀ ⊗ [3,10,3]   (unnormalised Scharr,
//!               reflect-101 inside the level)
//! ```
//!
//! Tolerance against OpenCV: levels and derivatives bit-exact, same level count. The buffers keep 16 spare columns
//! on the right (never read as image content) so the LK window loops can load whole `wide` vectors.
//!
//! Fast path: the vertical Scharr pass runs in `i16x16` lanes, the horizontal pass in `i16x16` lanes on a row
//! padded by one element each side; rows run in parallel through [`crate::par::row_bands`]. A pyramid can be
//! rebuilt in place ([`FlowPyramid::rebuild`]), which allocates nothing when the geometry is unchanged.

use super::sparse;
use crate::border::Border;
use crate::error::{Error, Result};
use crate::image::ImageView;
use crate::par;
use crate::pyramid;
use crate::simd::{self, SimdLevel};
use glam::Vec2;
use rayon::prelude::*;
use wide::i16x16;

/// Which derivatives a rebuild computes.
#[derive(Clone, Copy)]
enum Deriv<'a> {
    None,
    Full,
    /// Only where the LK windows of these points read (`sparse.rs`).
    Sparse(&'a [Vec2]),
}

/// Spare columns at the right of every padded row (see the module doc).
pub(crate) const SLACK: usize = 16;

/// One pyramid level: a padded image and (optionally) its padded interleaved derivative.
#[derive(Clone, Debug, Default)]
pub(crate) struct Level {
    pub(crate) w: usize,
    pub(crate) h: usize,
    /// Elements per padded image row (`w + 2·pad_x + SLACK`); the derivative rows hold twice as many.
    pub(crate) stride: usize,
    pub(crate) img: Vec<u8>,
    pub(crate) deriv: Vec<i16>,
}

/// An optical-flow pyramid (see the module doc). Build it with [`build_optical_flow_pyramid`].
#[derive(Clone, Debug, Default)]
pub struct FlowPyramid {
    pub(crate) pad: (usize, usize),
    pub(crate) levels: Vec<Level>,
    pub(crate) n: usize,
    pub(crate) with_derivatives: bool,
    /// Index tables for the padding, kept between rebuilds.
    scratch: Vec<usize>,
    /// Per level, where the sparse derivatives are needed (`Deriv::Sparse`), kept between rebuilds.
    marks: Vec<sparse::Marks>,
}

/// Validates a window size: both sides odd and at least 3.
pub(crate) fn check_win(what: &'static str, win: (usize, usize)) -> Result<()> {
    for (name, v) in [("win_size.0", win.0), ("win_size.1", win.1)] {
        if v < 3 || v % 2 == 0 {
            return Err(Error::invalid(what, name, v, "window sides must be odd and at least 3"));
        }
    }
    Ok(())
}

/// Number of the last level built for a `w × h` image (OpenCV's return value of `buildOpticalFlowPyramid`).
///
/// ```
/// use peregrine_kernels::flow::pyramid_max_level;
/// assert_eq!(pyramid_max_level((640, 480), (21, 21), 5), 4);
/// assert_eq!(pyramid_max_level((45, 45), (21, 21), 3), 1);
/// ```
#[must_use]
pub fn pyramid_max_level(size: (usize, usize), win: (usize, usize), max_level: usize) -> usize {
    let (mut w, mut h) = size;
    for level in 0..max_level {
        (w, h) = pyramid::pyr_down_size(w, h);
        if w <= win.0 || h <= win.1 {
            return level;
        }
    }
    max_level
}

/// Builds the optical-flow pyramid of `img` (OpenCV `buildOpticalFlowPyramid` with its default borders).
///
/// `max_level` is signed as in OpenCV and must be ≥ 0; `win_size` must have odd sides ≥ 3.
///
/// ```
/// use peregrine_kernels::{Image, flow::build_optical_flow_pyramid};
/// let img = Image::from_fn(640, 480, |x, y| ((x * 7 + y * 3) % 256) as u8);
/// let pyr = build_optical_flow_pyramid(img.view(), (21, 21), 5, true)?;
/// assert_eq!(pyr.max_level(), 4);
/// assert_eq!(pyr.image(1).size(), (320, 240));
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn build_optical_flow_pyramid(
    img: ImageView<'_, u8>,
    win_size: (usize, usize),
    max_level: i32,
    with_derivatives: bool,
) -> Result<FlowPyramid> {
    let mut p = FlowPyramid::default();
    p.rebuild(img, win_size, max_level, with_derivatives)?;
    Ok(p)
}

impl FlowPyramid {
    /// Rebuilds this pyramid for a new image, reusing its buffers (no allocation when the geometry is unchanged).
    pub fn rebuild(
        &mut self,
        img: ImageView<'_, u8>,
        win_size: (usize, usize),
        max_level: i32,
        with_derivatives: bool,
    ) -> Result<()> {
        self.rebuild_impl(img, win_size, max_level, if with_derivatives { Deriv::Full } else { Deriv::None }, false)
    }

    /// [`rebuild`](Self::rebuild) for `calc_optical_flow_pyr_lk`'s own pyramids, which nobody else reads: level 0
    /// is copied only in the frame that windows not [`inside`] the image read (the window loops read the caller's
    /// image for the others), and with `Some(pts)` the derivatives are computed only where the windows of `pts`
    /// read them (see `sparse.rs`).
    pub(crate) fn rebuild_for_points(
        &mut self,
        img: ImageView<'_, u8>,
        win_size: (usize, usize),
        max_level: i32,
        pts: Option<&[Vec2]>,
    ) -> Result<()> {
        self.rebuild_impl(img, win_size, max_level, pts.map_or(Deriv::None, Deriv::Sparse), true)
    }

    fn rebuild_impl(
        &mut self,
        img: ImageView<'_, u8>,
        win_size: (usize, usize),
        max_level: i32,
        mode: Deriv<'_>,
        frame0: bool,
    ) -> Result<()> {
        let with_derivatives = !matches!(mode, Deriv::None);
        const WHAT: &str = "build_optical_flow_pyramid";
        img.require_non_empty(WHAT)?;
        check_win(WHAT, win_size)?;
        if max_level < 0 {
            return Err(Error::invalid(WHAT, "max_level", max_level, "must be at least 0"));
        }
        let last = pyramid_max_level(img.size(), win_size, max_level as usize);
        let level = simd::level();
        self.pad = win_size;
        self.with_derivatives = with_derivatives;
        self.n = last + 1;
        if self.levels.len() < self.n {
            self.levels.resize_with(self.n, Level::default);
        }
        let (px, py) = win_size;
        let (mut w, mut h) = img.size();
        for l in 0..self.n {
            if l > 0 {
                (w, h) = pyramid::pyr_down_size(w, h);
            }
            let stride = w + 2 * px + SLACK;
            let rows = h + 2 * py;
            let lv = &mut self.levels[l];
            if (lv.w, lv.h, lv.stride) != (w, h, stride) || lv.img.len() != stride * rows {
                *lv = Level { w, h, stride, img: vec![0; stride * rows], deriv: Vec::new() };
            }
            if with_derivatives && lv.deriv.len() != 2 * stride * rows {
                lv.deriv = vec![0; 2 * stride * rows];
            }
            // Image content of the level, then its reflect-101 padding.
            if l == 0 && frame0 {
                copy_frame(img, &mut self.levels[0].img, stride, (px, py), win_size);
            } else if l == 0 {
                let roi = &mut self.levels[0].img[py * stride..(py + h) * stride];
                par::row_bands(roi, stride, |rows, band| {
                    for (i, y) in rows.enumerate() {
                        band[i * stride + px..i * stride + px + w].copy_from_slice(img.row(y));
                    }
                });
            } else {
                let (lo, hi) = self.levels.split_at_mut(l);
                // With a partial level 0 the caller's image is the source of level 1 (the same pixels).
                let prev = if l == 1 && frame0 { img } else { lo[l - 1].roi() };
                let cur = &mut hi[0];
                pyramid::down_into(
                    prev,
                    Border::Reflect101,
                    level,
                    &mut cur.img[py * stride..(py + h) * stride],
                    stride,
                    px,
                );
            }
            let lv = &mut self.levels[l];
            pad_reflect101(&mut lv.img, w, h, stride, px, py, &mut self.scratch);
            match mode {
                Deriv::None => {}
                Deriv::Full => {
                    let Level { img: im, deriv, .. } = lv;
                    let src = ImageView::new(&im[py * stride + px..], w, h, stride).expect("level geometry");
                    let dst = &mut deriv[py * 2 * stride..(py + h) * 2 * stride];
                    par::row_bands(dst, 2 * stride, |rows, band| {
                        scharr_band(src, level, rows, band, 2 * stride, 2 * px)
                    });
                }
                // After all levels (below).
                Deriv::Sparse(_) => {}
            }
        }
        if let Deriv::Sparse(pts) = mode {
            // All levels' derivatives in one parallel pass (levels and their row bands are the tasks), so that with
            // two threads the one that built the other frame's pyramid (no derivatives: the shorter job) shares
            // this work from its start instead of only the bands of the level being processed.
            if self.marks.len() < self.n {
                self.marks.resize_with(self.n, Default::default);
            }
            let src0 = frame0.then_some(img);
            self.levels[..self.n].par_iter_mut().zip(&mut self.marks[..self.n]).enumerate().for_each(|(l, (lv, m))| {
                sparse::scharr_for_points(lv, m, src0.filter(|_| l == 0), (px, py), level, pts, l, win_size);
            });
        }
        Ok(())
    }

    /// Number of the last level (OpenCV's return value); there are `max_level() + 1` levels.
    pub fn max_level(&self) -> usize {
        self.n - 1
    }

    /// The padding (= the window size the pyramid was built for).
    pub fn win_size(&self) -> (usize, usize) {
        self.pad
    }

    /// True when the derivatives were computed.
    pub fn has_derivatives(&self) -> bool {
        self.with_derivatives
    }

    /// Level `l` without its padding (panics if `l > max_level()`, like slice indexing).
    pub fn image(&self, l: usize) -> ImageView<'_, u8> {
        self.levels[..self.n][l].roi()
    }

    /// Level `l` with its padding: `(w + 2·win.0) × (h + 2·win.1)`.
    pub fn padded_image(&self, l: usize) -> ImageView<'_, u8> {
        let lv = &self.levels[..self.n][l];
        ImageView::new(&lv.img, lv.w + 2 * self.pad.0, lv.h + 2 * self.pad.1, lv.stride).expect("level geometry")
    }

    /// Interleaved `(Ix, Iy)` derivative of level `l` without padding: a view `2w` elements wide, or `None` when
    /// the pyramid was built without derivatives.
    pub fn deriv(&self, l: usize) -> Option<ImageView<'_, i16>> {
        let lv = &self.levels[..self.n][l];
        if !self.with_derivatives {
            return None;
        }
        let s = 2 * lv.stride;
        Some(ImageView::new(&lv.deriv[self.pad.1 * s + 2 * self.pad.0..], 2 * lv.w, lv.h, s).expect("deriv geometry"))
    }
}

impl Level {
    /// The un-padded level. Only valid once the pyramid's pad is known; the level keeps it implicitly in `stride`.
    pub(crate) fn roi(&self) -> ImageView<'_, u8> {
        let px = (self.stride - SLACK - self.w) / 2;
        let rows = self.img.len() / self.stride;
        let py = (rows - self.h) / 2;
        ImageView::new(&self.img[py * self.stride + px..], self.w, self.h, self.stride).expect("level geometry")
    }
}

/// Columns the window loops may read past a window's last pixel column (the `wide` loops load whole vectors:
/// `⌈w/8⌉·8 + 8 − w ≤ 15`).
pub(crate) const READ_PAST: usize = 16;

/// True when a window of `win` with corner `ip` reads only pixels of a `w × h` image: rows `ip.y ..= ip.y + win.1`
/// and columns `ip.x .. ip.x + win.0 + READ_PAST`.
#[inline]
pub(crate) fn inside(ip: (i32, i32), win: (usize, usize), w: usize, h: usize) -> bool {
    ip.0 >= 0 && ip.1 >= 0 && ip.0 as usize + win.0 + READ_PAST <= w && ip.1 as usize + win.1 < h
}

/// Copies into the padded level-0 buffer only the frame that windows not [`inside`] the image read: full rows in
/// the top and bottom `win.1 + 2` rows, the left and right `win.0 + READ_PAST + 8` columns of the others (all of
/// the image when it is smaller than twice that). The reflect-101 padding then reads only this frame.
fn copy_frame(img: ImageView<'_, u8>, buf: &mut [u8], stride: usize, pad: (usize, usize), win: (usize, usize)) {
    let (w, h) = img.size();
    let (sx, sy) = (win.0 + READ_PAST + 8, win.1 + 2);
    let full = w <= 2 * sx || h <= 2 * sy;
    for y in 0..h {
        let dst = &mut buf[(pad.1 + y) * stride + pad.0..(pad.1 + y) * stride + pad.0 + w];
        let src = img.row(y);
        if full || y < sy || y >= h - sy {
            dst.copy_from_slice(src);
        } else {
            dst[..sx].copy_from_slice(&src[..sx]);
            dst[w - sx..].copy_from_slice(&src[w - sx..]);
        }
    }
}

/// Fills the `px`/`py` padding of a level stored at (`px`, `py`) in `buf` by reflect-101 of its content.
/// `idx` is scratch for the column tables (reused between calls).
fn pad_reflect101(buf: &mut [u8], w: usize, h: usize, stride: usize, px: usize, py: usize, idx: &mut Vec<usize>) {
    idx.clear();
    idx.extend((0..px).map(|i| Border::Reflect101.index(i as isize - px as isize, w).unwrap_or(0)));
    idx.extend((0..px).map(|i| Border::Reflect101.index((w + i) as isize, w).unwrap_or(0)));
    let (xi, xr) = idx.split_at(px);
    for y in py..py + h {
        let row = &mut buf[y * stride..(y + 1) * stride];
        for i in 0..px {
            row[i] = row[px + xi[i]];
            row[px + w + i] = row[px + xr[i]];
        }
    }
    let full = w + 2 * px;
    for i in 0..py {
        let top = py + Border::Reflect101.index(i as isize - py as isize, h).unwrap_or(0);
        buf.copy_within(top * stride..top * stride + full, i * stride);
        let bot = py + Border::Reflect101.index((h + i) as isize, h).unwrap_or(0);
        buf.copy_within(bot * stride..bot * stride + full, (py + h + i) * stride);
    }
}

/// Scharr derivative rows `rows` of `src` into `band`, interleaved, row `y` at `(y − rows.start)·dstride + x_off`.
pub(crate) fn scharr_band(
    src: ImageView<'_, u8>,
    level: SimdLevel,
    rows: std::ops::Range<usize>,
    band: &mut [i16],
    dstride: usize,
    x_off: usize,
) {
    // Vertical pass results with one element of reflect-101 padding on each side.
    SCHARR_ROWS.with(|c| match c.try_borrow_mut() {
        Ok(mut rows_buf) => {
            let (t0, t1) = &mut *rows_buf;
            scharr_rows(src, level, rows.clone(), band, dstride, x_off, t0, t1);
        }
        Err(_) => scharr_rows(src, level, rows.clone(), band, dstride, x_off, &mut Vec::new(), &mut Vec::new()),
    });
}

thread_local! {
    /// The two vertical-pass rows of [`scharr_band`], kept per thread so that rebuilding allocates nothing.
    static SCHARR_ROWS: std::cell::RefCell<(Vec<i16>, Vec<i16>)> = Default::default();
}

fn scharr_rows(
    src: ImageView<'_, u8>,
    level: SimdLevel,
    rows: std::ops::Range<usize>,
    band: &mut [i16],
    dstride: usize,
    x_off: usize,
    t0: &mut Vec<i16>,
    t1: &mut Vec<i16>,
) {
    let (w, h) = src.size();
    t0.clear();
    t0.resize(w + 2, 0);
    t1.clear();
    t1.resize(w + 2, 0);
    for (i, y) in rows.enumerate() {
        let yi = y as isize;
        let r0 = src.row(Border::Reflect101.index(yi - 1, h).unwrap_or(0));
        let r1 = src.row(y);
        let r2 = src.row(Border::Reflect101.index(yi + 1, h).unwrap_or(0));
        let out = &mut band[i * dstride + x_off..i * dstride + x_off + 2 * w];
        match level {
            SimdLevel::Scalar => {
                vertical_scalar(r0, r1, r2, &mut t0[1..=w], &mut t1[1..=w]);
                edge(t0, t1, w);
                horizontal_scalar(t0, t1, out);
            }
            SimdLevel::Wide => {
                vertical_fast(r0, r1, r2, &mut t0[1..=w], &mut t1[1..=w]);
                edge(t0, t1, w);
                horizontal_fast(t0, t1, out);
            }
        }
    }
}

fn edge(t0: &mut [i16], t1: &mut [i16], w: usize) {
    let (l, r) = if w > 1 { (2, w - 1) } else { (1, 1) };
    t0[0] = t0[l];
    t1[0] = t1[l];
    t0[w + 1] = t0[r];
    t1[w + 1] = t1[r];
}

fn vertical_scalar(r0: &[u8], r1: &[u8], r2: &[u8], t0: &mut [i16], t1: &mut [i16]) {
    for x in 0..t0.len() {
        let (a, b, c) = (i16::from(r0[x]), i16::from(r1[x]), i16::from(r2[x]));
        t0[x] = (a + c) * 3 + b * 10;
        t1[x] = c - a;
    }
}

fn vertical_fast(r0: &[u8], r1: &[u8], r2: &[u8], t0: &mut [i16], t1: &mut [i16]) {
    let n = t0.len() / 16 * 16;
    let (c3, c10) = (i16x16::splat(3), i16x16::splat(10));
    for x in (0..n).step_by(16) {
        let l = |r: &[u8]| i16x16::from(wide::u8x16::from(&r[x..x + 16]));
        let (a, b, c) = (l(r0), l(r1), l(r2));
        t0[x..x + 16].copy_from_slice(&((a + c) * c3 + b * c10).to_array());
        t1[x..x + 16].copy_from_slice(&(c - a).to_array());
    }
    vertical_scalar(&r0[n..], &r1[n..], &r2[n..], &mut t0[n..], &mut t1[n..]);
}

/// `t0`, `t1` are padded by one element each side; `out` receives `2·(t0.len() − 2)` interleaved values.
fn horizontal_scalar(t0: &[i16], t1: &[i16], out: &mut [i16]) {
    for x in 0..out.len() / 2 {
        out[2 * x] = t0[x + 2] - t0[x];
        out[2 * x + 1] = (t1[x] + t1[x + 2]) * 3 + t1[x + 1] * 10;
    }
}

fn horizontal_fast(t0: &[i16], t1: &[i16], out: &mut [i16]) {
    let w = out.len() / 2;
    let n = w / 16 * 16;
    let (c3, c10) = (i16x16::splat(3), i16x16::splat(10));
    for x in (0..n).step_by(16) {
        let l = |t: &[i16], o: usize| i16x16::from(&t[x + o..x + o + 16]);
        let ix = (l(t0, 2) - l(t0, 0)).to_array();
        let iy = ((l(t1, 0) + l(t1, 2)) * c3 + l(t1, 1) * c10).to_array();
        for (k, o) in out[2 * x..2 * x + 32].chunks_exact_mut(2).enumerate() {
            o[0] = ix[k];
            o[1] = iy[k];
        }
    }
    horizontal_scalar(&t0[n..], &t1[n..], &mut out[2 * n..]);
}
