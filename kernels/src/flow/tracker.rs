//! A frame-to-frame point tracker that keeps its pyramids and buffers between frames.
//!
//! ```text
//! set_frame(f0):          P ← pyramid(f0) with derivatives
//! track(f1, pts):         N ← pyramid(f1) with derivatives (in place, no allocation once sizes are stable)
//!                         fwd = LK(P → N, pts)
//!                         if forward-backward: bwd = LK(N → P, fwd.next_pts, guess = pts);
//!                             status &= |bwd − pts| ≤ threshold
//!                         swap(P, N)              (f1's pyramid is the next call's previous frame)
//! ```
//!
//! Each frame's pyramid is built exactly once, with derivatives, because it serves as the previous frame on the next
//! call. The results equal [`calc_optical_flow_pyr_lk`](super::calc_optical_flow_pyr_lk) on the two images.

use super::lk::{LkOutput, LkParams, calc_optical_flow_pyr_lk_pyramids, resolve};
use super::pyramid::FlowPyramid;
use crate::error::{Error, Result, check_finite};
use crate::image::ImageView;
use glam::Vec2;

/// Frame-to-frame LK tracker (see the module doc).
///
/// ```
/// use peregrine_kernels::{Image, flow::{Tracker, LkParams}};
/// use glam::Vec2;
/// let f = |x: f32, y: f32| (128.0 + 60.0 * (x * 0.21).sin() * (y * 0.17).cos()) as u8;
/// let a = Image::from_fn(96, 80, |x, y| f(x as f32, y as f32));
/// let b = Image::from_fn(96, 80, |x, y| f(x as f32 - 1.0, y as f32));
/// let mut t = Tracker::new(LkParams::default())?.with_forward_backward(0.5)?;
/// t.set_frame(a.view())?;
/// let out = t.track(b.view(), &[Vec2::new(48.0, 40.0)])?;
/// assert!(out.status[0] && (out.next_pts[0].x - 49.0).abs() < 0.2);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Tracker {
    params: LkParams,
    fb_threshold: Option<f32>,
    prev: FlowPyramid,
    next: FlowPyramid,
    has_prev: bool,
    out: LkOutput,
    back: LkOutput,
}

impl Tracker {
    /// A tracker with these parameters (validated now). `use_initial_flow` is ignored by [`Tracker::track`]; use
    /// [`Tracker::track_with_guess`].
    pub fn new(params: LkParams) -> Result<Self> {
        resolve("Tracker::new", &params)?;
        Ok(Tracker {
            params,
            fb_threshold: None,
            prev: FlowPyramid::default(),
            next: FlowPyramid::default(),
            has_prev: false,
            out: LkOutput::default(),
            back: LkOutput::default(),
        })
    }

    /// Enables the forward-backward check: a point whose backward track lands more than `max_round_trip` pixels
    /// from where it started gets status false.
    pub fn with_forward_backward(mut self, max_round_trip: f32) -> Result<Self> {
        check_finite("Tracker::with_forward_backward", "max_round_trip", f64::from(max_round_trip))?;
        if max_round_trip < 0.0 {
            return Err(Error::invalid(
                "Tracker::with_forward_backward",
                "max_round_trip",
                max_round_trip,
                "must be ≥ 0",
            ));
        }
        self.fb_threshold = Some(max_round_trip);
        Ok(self)
    }

    /// The parameters.
    pub fn params(&self) -> &LkParams {
        &self.params
    }

    /// Sets the previous frame without tracking (the first frame of a sequence).
    pub fn set_frame(&mut self, frame: ImageView<'_, u8>) -> Result<()> {
        self.prev.rebuild(frame, self.params.win_size, self.params.max_level, true)?;
        self.has_prev = true;
        Ok(())
    }

    /// Tracks `pts` from the previous frame into `frame`, which then becomes the previous frame.
    pub fn track(&mut self, frame: ImageView<'_, u8>, pts: &[Vec2]) -> Result<&LkOutput> {
        self.track_inner(frame, pts, None)
    }

    /// [`Tracker::track`] starting from initial guesses (OpenCV's `OPTFLOW_USE_INITIAL_FLOW`).
    pub fn track_with_guess(&mut self, frame: ImageView<'_, u8>, pts: &[Vec2], guess: &[Vec2]) -> Result<&LkOutput> {
        self.track_inner(frame, pts, Some(guess))
    }

    fn track_inner(&mut self, frame: ImageView<'_, u8>, pts: &[Vec2], guess: Option<&[Vec2]>) -> Result<&LkOutput> {
        const WHAT: &str = "Tracker::track";
        if !self.has_prev {
            return Err(Error::invalid(WHAT, "frame", "none yet", "call set_frame with the first frame"));
        }
        frame.require_non_empty(WHAT)?;
        let prev_size = self.prev.image(0).size();
        if frame.size() != prev_size {
            return Err(Error::SizeMismatch { what: "Tracker::track: frame", expected: prev_size, got: frame.size() });
        }
        self.next.rebuild(frame, self.params.win_size, self.params.max_level, true)?;
        let fwd = LkParams { use_initial_flow: guess.is_some(), ..self.params };
        calc_optical_flow_pyr_lk_pyramids(&self.prev, &self.next, pts, guess, &fwd, &mut self.out)?;
        if let Some(thr) = self.fb_threshold {
            let bwd = LkParams { use_initial_flow: true, ..self.params };
            calc_optical_flow_pyr_lk_pyramids(
                &self.next,
                &self.prev,
                &self.out.next_pts,
                Some(pts),
                &bwd,
                &mut self.back,
            )?;
            for i in 0..pts.len() {
                let ok = self.back.status[i] && (self.back.next_pts[i] - pts[i]).length() <= thr;
                self.out.status[i] &= ok;
            }
        }
        std::mem::swap(&mut self.prev, &mut self.next);
        Ok(&self.out)
    }
}
