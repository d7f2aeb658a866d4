//! Pyramidal Lucas-Kanade sparse optical flow, matching OpenCV 5.1's `calcOpticalFlowPyrLK` to ≤ 1e-3 px.
//!
//! ```text
//! for L = max_level … 0:
//!     p = prev_pt / 2^L;  q = (L == max_level) ? (guess or p) / 2^L : 2·q
//!     p −= halfwin; ip = floor(p); out of range (ip.x < −win.w, ip.x ≥ cols, same in y) → skip (status 0 if L = 0)
//!     patch I (×32), Ix, Iy at p with 14-bit bilinear weights;  A = Σ [Ix² IxIy; IxIy Iy²] · 2⁻²⁰
//!     λmin = (A11 + A22 − √((A11 − A22)² + 4A12²)) / (2·w·h);  λmin < min_eig_threshold or det < FLT_EPSILON → skip
//!     q −= halfwin; repeat max_count times:
//!         iq = floor(q), range test as above (status 0 if L = 0);  diff = J(q)·32 − I
//!         b = Σ diff·[Ix, Iy] · 2⁻²⁰;  δ = A⁻¹·(−b);  q += δ
//!         stop if |δ|² ≤ ε²;  if |δ + δprev| < 0.01 in x and y: q −= δ/2, stop
//! err (L = 0, status 1) = Σ|diff| / (32·w·h) at the final point, or λmin with get_min_eigenvals
//! ```
//!
//! Everything OpenCV does in fixed point is reproduced: the 14-bit weights rounded half-to-even in f32, the ×32
//! intensities, the range tests, the oscillation rule, f32 arithmetic for the 2×2 solve and the step, the f64
//! comparison of `|δ|²` with `ε²`, and the f32 summation order of OpenCV's SSE window loops (see `window.rs`: a
//! 1-ulp difference there shows up as ~1e-4 px through the fixed-point weights). Border rule: the pyramid's
//! padding (reflect-101 images, zero derivatives).
//!
//! Tolerance against OpenCV: bit-exact. Measured with `examples/flow_parity.rs` against cv2 5.1.0 on 200 runs
//! (motorcycle stereo pair; camera and coins warped by a sub-pixel translation, a 1.3° rotation and a 1.021 scaling;
//! windows 9, 15, 21, 31; max_level 0..4; ~400 GFTT points plus 28 points on, near and outside the borders):
//! 59 920 point-runs, status 100 % equal, next points and err identical (max |Δ| = 0).
//!
//! Parallelism: points are independent and run on the rayon pool in chunks, in order of their row so that
//! consecutive points share cached image bands; each point goes through all levels in one task, so results depend
//! neither on the thread count nor on the order. Per-thread scratch is kept in a thread-local buffer.
//!
//! Pyramids built inside [`calc_optical_flow_pyr_lk`] (kept per calling thread, never returned) do only the work
//! the windows need, with identical results: the previous frame's Scharr derivatives are computed only in the
//! 32-pixel chunks of the rows the windows of `prev_pts` read (`sparse.rs`; 16 % of level 0 on the 1080p bench),
//! and level 0 of both frames is copied into its padded buffer only in the border frame read by windows not
//! [`inside`] the image: the others read the caller's image directly.

// The intrinsics window loops of this build: AVX-512BW (`z512.rs`) or, without it, AVX2 (`avx2.rs`); both have
// the same interface, and every AVX-512BW build also has AVX2, so the code below needs one cfg.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    not(all(target_feature = "avx512bw", target_feature = "avx512vl"))
))]
use super::avx2::{self as fast, Patch8 as FastPatch};
use super::pyramid::{FlowPyramid, Level, check_win, inside};
use super::window::{self, Patch, Src};
#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl"))]
use super::z512::{self as fast, Patch16 as FastPatch};
use crate::criteria::TermCriteria;
use crate::error::{Error, Result, check_finite};
use crate::image::ImageView;
use crate::simd::{self, SimdLevel};
use glam::Vec2;
use rayon::prelude::*;
use std::cell::RefCell;

/// Parameters of [`calc_optical_flow_pyr_lk`], defaults as OpenCV's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LkParams {
    /// Window size (width, height), odd sides ≥ 3. Default (21, 21).
    pub win_size: (usize, usize),
    /// Highest pyramid level (0 = no pyramid). Signed as in OpenCV, must be ≥ 0. Default 3.
    pub max_level: i32,
    /// Iteration stop: count (clamped to 0..=100 as OpenCV, default 30) and step ε (0..=10, default 0.01).
    pub criteria: TermCriteria,
    /// `OPTFLOW_USE_INITIAL_FLOW`: start from the guesses passed as `next_pts`.
    pub use_initial_flow: bool,
    /// `OPTFLOW_LK_GET_MIN_EIGENVALS`: report the minimum eigenvalue as `err` instead of the residual.
    pub get_min_eigenvals: bool,
    /// Points whose normalised minimum eigenvalue is below this are dropped. Default 1e-4.
    pub min_eig_threshold: f64,
}

impl Default for LkParams {
    fn default() -> Self {
        LkParams {
            win_size: (21, 21),
            max_level: 3,
            criteria: TermCriteria::new(30, 0.01),
            use_initial_flow: false,
            get_min_eigenvals: false,
            min_eig_threshold: 1e-4,
        }
    }
}

/// Output of the tracker: one entry per input point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LkOutput {
    /// Tracked positions in the next frame.
    pub next_pts: Vec<Vec2>,
    /// True where the point was tracked.
    pub status: Vec<bool>,
    /// Mean absolute residual (0..255 units) or the minimum eigenvalue (see [`LkParams::get_min_eigenvals`]).
    pub err: Vec<f32>,
}

/// Validated parameters in the form the per-point loop uses.
#[derive(Clone, Copy)]
pub(crate) struct Resolved {
    win: (usize, usize),
    max_count: u32,
    eps2: f64,
    use_initial: bool,
    min_eig: bool,
    min_eig_threshold: f32,
}

pub(crate) fn resolve(what: &'static str, p: &LkParams) -> Result<Resolved> {
    check_win(what, p.win_size)?;
    if p.max_level < 0 {
        return Err(Error::invalid(what, "max_level", p.max_level, "must be at least 0"));
    }
    let eps = match p.criteria.epsilon {
        Some(e) => {
            check_finite(what, "criteria.epsilon", e)?;
            if e < 0.0 {
                return Err(Error::invalid(what, "criteria.epsilon", e, "must be at least 0"));
            }
            e.min(10.0)
        }
        None => 0.01,
    };
    let max_count = p.criteria.max_count.map_or(30, |c| c.min(100));
    check_finite(what, "min_eig_threshold", p.min_eig_threshold)?;
    Ok(Resolved {
        win: p.win_size,
        max_count,
        eps2: eps * eps,
        use_initial: p.use_initial_flow,
        min_eig: p.get_min_eigenvals,
        min_eig_threshold: p.min_eig_threshold as f32,
    })
}

fn check_points(what: &'static str, pts: &[Vec2], name: &str) -> Result<()> {
    // Names are formatted only for the error, so that a valid call allocates nothing here.
    match pts.iter().position(|p| !p.is_finite()) {
        None => Ok(()),
        Some(i) => {
            check_finite(what, &format!("{name}[{i}].x"), f64::from(pts[i].x))?;
            check_finite(what, &format!("{name}[{i}].y"), f64::from(pts[i].y))
        }
    }
}

/// Tracks `prev_pts` from `prev` to `next` (OpenCV `calcOpticalFlowPyrLK` given two images: both pyramids are
/// built inside). `guess` holds the initial positions when [`LkParams::use_initial_flow`] is set.
///
/// Points outside the image get status false, as in OpenCV. Errors on empty or differently sized images, bad
/// parameters, non-finite points, or a `guess` of the wrong length.
///
/// ```
/// use peregrine_kernels::{Image, flow::{calc_optical_flow_pyr_lk, LkParams}};
/// use glam::Vec2;
/// let f = |x: f32, y: f32| (128.0 + 60.0 * (x * 0.21).sin() * (y * 0.17).cos()) as u8;
/// let a = Image::from_fn(96, 80, |x, y| f(x as f32, y as f32));
/// let b = Image::from_fn(96, 80, |x, y| f(x as f32 - 1.0, y as f32 - 2.0));
/// let out = calc_optical_flow_pyr_lk(a.view(), b.view(), &[Vec2::new(40.0, 40.0)], None, &LkParams::default())?;
/// assert!(out.status[0]);
/// assert!((out.next_pts[0] - Vec2::new(41.0, 42.0)).length() < 0.2);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn calc_optical_flow_pyr_lk(
    prev: ImageView<'_, u8>,
    next: ImageView<'_, u8>,
    prev_pts: &[Vec2],
    guess: Option<&[Vec2]>,
    params: &LkParams,
) -> Result<LkOutput> {
    const WHAT: &str = "calc_optical_flow_pyr_lk";
    prev.require_non_empty(WHAT)?;
    next.require_non_empty(WHAT)?;
    if prev.size() != next.size() {
        return Err(Error::SizeMismatch {
            what: "calc_optical_flow_pyr_lk: next image",
            expected: prev.size(),
            got: next.size(),
        });
    }
    resolve(WHAT, params)?;
    let run = |pp: &mut FlowPyramid, np: &mut FlowPyramid| -> Result<LkOutput> {
        // The two pyramids are independent: with two or more threads they build side by side (each level's rows
        // may split further), which keeps both threads busy on the small levels too; the previous frame's
        // derivatives come last, in one pass over all its levels that the other thread joins when its pyramid is
        // done (2 threads, 640×480: 0.27 → 0.18 ms for this step).
        let (a, b) = rayon::join(
            || pp.rebuild_for_points(prev, params.win_size, params.max_level, Some(prev_pts)),
            || np.rebuild_for_points(next, params.win_size, params.max_level, None),
        );
        a?;
        b?;
        let mut out = LkOutput::default();
        calc_core(pp, np, Some((prev, next)), prev_pts, guess, params, &mut out, simd::level())?;
        Ok(out)
    };
    // The two pyramids are kept per calling thread and rebuilt in place, so repeated calls on same-sized frames
    // allocate nothing for them (the buffers stay allocated until the thread ends). If the cache is already in use
    // on this thread (a call nested through rayon work stealing), fresh pyramids are used instead.
    PYRAMIDS.with(|c| match c.try_borrow_mut() {
        Ok(mut pair) => {
            let (pp, np) = &mut *pair;
            run(pp, np)
        }
        Err(_) => run(&mut FlowPyramid::default(), &mut FlowPyramid::default()),
    })
}

thread_local! {
    static PYRAMIDS: RefCell<(FlowPyramid, FlowPyramid)> = RefCell::new(Default::default());
}

/// [`calc_optical_flow_pyr_lk`] on pyramids already built (OpenCV given pyramids): `prev` must have derivatives,
/// both must be padded by at least `params.win_size` and have equal level sizes. Uses
/// `min(params.max_level, prev.max_level(), next.max_level())` levels. Writes into `out`, reusing its vectors.
pub fn calc_optical_flow_pyr_lk_pyramids(
    prev: &FlowPyramid,
    next: &FlowPyramid,
    prev_pts: &[Vec2],
    guess: Option<&[Vec2]>,
    params: &LkParams,
    out: &mut LkOutput,
) -> Result<()> {
    calc_impl(prev, next, prev_pts, guess, params, out, simd::level())
}

/// [`calc_optical_flow_pyr_lk_pyramids`] at a chosen implementation level (tests compare the two).
pub(crate) fn calc_impl(
    prev: &FlowPyramid,
    next: &FlowPyramid,
    prev_pts: &[Vec2],
    guess: Option<&[Vec2]>,
    params: &LkParams,
    out: &mut LkOutput,
    level: SimdLevel,
) -> Result<()> {
    calc_core(prev, next, None, prev_pts, guess, params, out, level)
}

/// The two frames' level 0 as the caller's images, for pyramids whose level 0 holds only the frame that
/// windows not [`inside`] the image read (`FlowPyramid::rebuild_for_points`).
pub(crate) type Level0<'a> = Option<(ImageView<'a, u8>, ImageView<'a, u8>)>;

#[allow(clippy::too_many_arguments)]
pub(crate) fn calc_core(
    prev: &FlowPyramid,
    next: &FlowPyramid,
    l0: Level0<'_>,
    prev_pts: &[Vec2],
    guess: Option<&[Vec2]>,
    params: &LkParams,
    out: &mut LkOutput,
    level: SimdLevel,
) -> Result<()> {
    const WHAT: &str = "calc_optical_flow_pyr_lk";
    let r = resolve(WHAT, params)?;
    if !prev.has_derivatives() {
        return Err(Error::invalid(
            WHAT,
            "prev",
            "pyramid without derivatives",
            "build it with with_derivatives = true",
        ));
    }
    for (name, p) in [("prev", prev), ("next", next)] {
        if p.levels.is_empty() || p.n == 0 {
            return Err(Error::EmptyImage { what: WHAT, width: 0, height: 0 });
        }
        if p.pad.0 < r.win.0 || p.pad.1 < r.win.1 {
            return Err(Error::invalid(
                WHAT,
                "win_size",
                format!("{:?} > {name} pyramid padding {:?}", r.win, p.pad),
                "the pyramid was built for a smaller window",
            ));
        }
    }
    let max_level = (params.max_level as usize).min(prev.max_level()).min(next.max_level());
    for l in 0..=max_level {
        let (a, b) = (&prev.levels[l], &next.levels[l]);
        if (a.w, a.h) != (b.w, b.h) {
            return Err(Error::SizeMismatch {
                what: "calc_optical_flow_pyr_lk: next pyramid level",
                expected: (a.w, a.h),
                got: (b.w, b.h),
            });
        }
    }
    check_points(WHAT, prev_pts, "prev_pts")?;
    if r.use_initial {
        let g = guess
            .ok_or_else(|| Error::invalid(WHAT, "guess", "None", "use_initial_flow needs the initial positions"))?;
        if g.len() != prev_pts.len() {
            return Err(Error::invalid(WHAT, "guess", g.len(), "must have one entry per point"));
        }
        check_points(WHAT, g, "guess")?;
    }
    let n = prev_pts.len();
    out.next_pts.clear();
    out.next_pts.resize(n, Vec2::ZERO);
    out.status.clear();
    out.status.resize(n, true);
    out.err.clear();
    out.err.resize(n, 0.0);
    let ctx = Ctx { prev, next, l0, r, max_level, level };
    const CHUNK: usize = 16;
    // Points run in order of their row (then column), so consecutive points read overlapping bands of every level
    // and their windows are mostly in cache; a point's result does not depend on the order, so the output is the
    // same. The order and the results in that order are per-thread buffers of the caller (fresh ones when a call is
    // nested through rayon work stealing).
    let mut run = |order: &mut Vec<u32>, res: &mut Vec<PointResult>| {
        order.clear();
        order.extend(0..n as u32);
        // Saturating casts: points are finite (checked), far-away ones sort to the ends.
        order.sort_unstable_by_key(|&i| {
            let p = prev_pts[i as usize];
            (p.y as i32, p.x as i32, i)
        });
        res.clear();
        res.resize(n, (Vec2::ZERO, true, 0.0));
        res.par_chunks_mut(CHUNK).zip(order.par_chunks(CHUNK)).for_each(|(rs, ids)| {
            SCRATCH.with(|s| {
                let scratch = &mut *s.borrow_mut();
                for (o, &i) in rs.iter_mut().zip(ids) {
                    let i = i as usize;
                    let g = if r.use_initial { guess.map(|g| g[i]) } else { None };
                    *o = ctx.track(prev_pts[i], g, scratch);
                }
            })
        });
        for (&i, &(p, st, e)) in order.iter().zip(res.iter()) {
            let i = i as usize;
            (out.next_pts[i], out.status[i], out.err[i]) = (p, st, e);
        }
    };
    ORDER.with(|c| match c.try_borrow_mut() {
        Ok(mut b) => {
            let (order, res) = &mut *b;
            run(order, res)
        }
        Err(_) => run(&mut Vec::new(), &mut Vec::new()),
    });
    Ok(())
}

/// One point's `(next point, status, err)`.
type PointResult = (Vec2, bool, f32);

thread_local! {
    /// The processing order of [`calc_impl`] and its results in that order.
    static ORDER: RefCell<(Vec<u32>, Vec<PointResult>)> = RefCell::new(Default::default());
}

/// Per-thread patch buffers, one per family of window loops.
#[derive(Default)]
struct Scratch {
    patch: Patch,
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    fast: FastPatch,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// The window loops a call runs: the scalar oracle, `wide` `i32x8` lanes, or, for windows up to 31 × 31, `i16x32`
/// lanes (AVX-512 builds, `z512.rs`) or `i16x8` chunks (AVX2 builds, `avx2.rs`). All give bit-identical results.
#[derive(Clone, Copy, PartialEq)]
enum Loops {
    Scalar,
    Wide,
    /// `fast`: `z512.rs` or `avx2.rs`, whichever the build has.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    Fast,
}

impl Loops {
    fn pick(level: SimdLevel, win: (usize, usize)) -> Loops {
        match level {
            SimdLevel::Scalar => Loops::Scalar,
            #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
            SimdLevel::Wide if win.0 <= fast::MAX_WIN && win.1 <= fast::MAX_WIN => Loops::Fast,
            SimdLevel::Wide => {
                let _ = win;
                Loops::Wide
            }
        }
    }
}

struct Ctx<'a> {
    prev: &'a FlowPyramid,
    next: &'a FlowPyramid,
    l0: Level0<'a>,
    r: Resolved,
    max_level: usize,
    level: SimdLevel,
}

#[inline]
fn out_of_range(ip: (i32, i32), win: (usize, usize), lv: &Level) -> bool {
    ip.0 < -(win.0 as i32) || ip.0 >= lv.w as i32 || ip.1 < -(win.1 as i32) || ip.1 >= lv.h as i32
}

/// `2^−l` in f32, as OpenCV computes it.
#[inline]
fn level_scale(l: usize) -> f32 {
    (1.0 / f64::from(1u32 << l)) as f32
}

/// A point's position at level `l` (before the half-window shift); `sparse.rs` marks the windows from it.
#[inline]
pub(crate) fn level_point(pt: Vec2, l: usize) -> Vec2 {
    pt * level_scale(l)
}

#[inline]
fn floor_i(v: f32) -> i32 {
    v.floor() as i32
}

impl Ctx<'_> {
    /// Buffer offset of window corner `ip` in a level of a pyramid padded by `pad`.
    #[inline]
    fn offset(ip: (i32, i32), pad: (usize, usize), stride: usize, cn: usize) -> usize {
        let col = (ip.0 + pad.0 as i32) as usize;
        let row = (ip.1 + pad.1 as i32) as usize;
        row * stride * cn + col * cn
    }

    /// Where the window with corner `ip` of level `l` reads its pixels: the caller's image (frame `k` of
    /// `l0`) when level 0 is held in part and the window lies [`inside`] it, else the padded level.
    #[inline]
    fn img_src<'b>(&'b self, k: usize, l: usize, lv: &'b Level, pad: (usize, usize), ip: (i32, i32)) -> Src<'b, u8> {
        if l == 0
            && let Some(v) = self.l0.map(|p| if k == 0 { p.0 } else { p.1 })
            && inside(ip, self.r.win, lv.w, lv.h)
        {
            return Src { buf: v.data(), stride: v.stride(), at: ip.1 as usize * v.stride() + ip.0 as usize };
        }
        Src { buf: &lv.img, stride: lv.stride, at: Self::offset(ip, pad, lv.stride, 1) }
    }

    /// One point through every level: `(next point, status, err)`.
    fn track(&self, prev_pt: Vec2, guess: Option<Vec2>, scratch: &mut Scratch) -> (Vec2, bool, f32) {
        let r = &self.r;
        let (ww, wh) = r.win;
        let half = Vec2::new((ww - 1) as f32 * 0.5, (wh - 1) as f32 * 0.5);
        let (mut status, mut err) = (true, 0.0f32);
        let mut next_pt = Vec2::ZERO;
        let loops = Loops::pick(self.level, r.win);
        let patch = &mut scratch.patch;
        match loops {
            #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
            Loops::Fast => scratch.fast.prepare(ww, wh),
            _ => patch.prepare(ww, wh),
        }
        for l in (0..=self.max_level).rev() {
            let mut p = level_point(prev_pt, l);
            let mut q = if l == self.max_level { guess.map_or(p, |g| g * level_scale(l)) } else { next_pt * 2.0 };
            next_pt = q;
            let (lp, ln) = (&self.prev.levels[l], &self.next.levels[l]);
            p -= half;
            let ip = (floor_i(p.x), floor_i(p.y));
            if out_of_range(ip, r.win, lp) {
                if l == 0 {
                    status = false;
                    err = 0.0;
                }
                continue;
            }
            let wt = window::weights(p.x - ip.0 as f32, p.y - ip.1 as f32);
            let img = self.img_src(0, l, lp, self.prev.pad, ip);
            let der = Src { buf: &lp.deriv, stride: 2 * lp.stride, at: Self::offset(ip, self.prev.pad, lp.stride, 2) };
            let ia = match loops {
                Loops::Scalar => {
                    window::extract_scalar(img, der, wt, patch, ww, wh);
                    window::a_sums(patch, ww, wh, false)
                }
                Loops::Wide => {
                    window::extract_fast(img, der, wt, patch, ww, wh);
                    window::a_sums(patch, ww, wh, true)
                }
                #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
                Loops::Fast => fast::extract(img, der, wt, &mut scratch.fast),
            };
            const FLT_SCALE: f32 = 1.0 / (1 << 20) as f32;
            let (a11, a12, a22) = (ia[0] * FLT_SCALE, ia[1] * FLT_SCALE, ia[2] * FLT_SCALE);
            let det = a11 * a22 - a12 * a12;
            let min_eig = (a22 + a11 - ((a11 - a22) * (a11 - a22) + 4.0 * a12 * a12).sqrt()) / (2 * ww * wh) as f32;
            if r.min_eig {
                err = min_eig;
            }
            if min_eig < r.min_eig_threshold || det < f32::EPSILON {
                if l == 0 {
                    status = false;
                }
                continue;
            }
            let inv = 1.0 / det;
            q -= half;
            let mut prev_delta = Vec2::ZERO;
            for j in 0..r.max_count {
                let iq = (floor_i(q.x), floor_i(q.y));
                if out_of_range(iq, r.win, ln) {
                    if l == 0 {
                        status = false;
                    }
                    break;
                }
                let wt = window::weights(q.x - iq.0 as f32, q.y - iq.1 as f32);
                let jm = self.img_src(1, l, ln, self.next.pad, iq);
                let (ib1, ib2) = match loops {
                    Loops::Scalar => window::mismatch_scalar(jm, wt, patch, ww, wh),
                    Loops::Wide => window::mismatch_fast(jm, wt, patch, ww, wh),
                    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
                    Loops::Fast => fast::mismatch(jm, wt, &mut scratch.fast),
                };
                let (b1, b2) = (ib1 * FLT_SCALE, ib2 * FLT_SCALE);
                let delta = Vec2::new((a12 * b2 - a22 * b1) * inv, (a12 * b1 - a11 * b2) * inv);
                q += delta;
                next_pt = q + half;
                let (dx, dy) = (f64::from(delta.x), f64::from(delta.y));
                if dx * dx + dy * dy <= r.eps2 {
                    break;
                }
                if j > 0
                    && f64::from((delta.x + prev_delta.x).abs()) < 0.01
                    && f64::from((delta.y + prev_delta.y).abs()) < 0.01
                {
                    next_pt -= delta * 0.5;
                    break;
                }
                prev_delta = delta;
            }
            if status && l == 0 && !r.min_eig {
                let q = next_pt - half;
                let iq = (floor_i(q.x), floor_i(q.y));
                if out_of_range(iq, r.win, ln) {
                    status = false;
                    continue;
                }
                let wt = window::weights(q.x - iq.0 as f32, q.y - iq.1 as f32);
                let jm = self.img_src(1, l, ln, self.next.pad, iq);
                let s = match loops {
                    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
                    Loops::Fast => fast::abs_diff_sum(jm, wt, &scratch.fast),
                    _ => window::abs_diff_sum(jm, wt, patch, ww, wh),
                };
                err = s as f32 / (32 * ww * wh) as f32;
            }
        }
        (next_pt, status, err)
    }
}
