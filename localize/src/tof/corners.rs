//! Steps 1–2: depth → grey, Harris corners at two levels, 3D coordinates of each corner, height filter.
//!
//! ```text
//! valid(p)  = z(p) > 0 and x, y, z finite                         (non-finite pixels are counted, then invalid)
//! I_d(p)    = clamp(round(255 · (z − z_near) / (z_far − z_near)), 0, 255)   near = dark, far = light
//! flying p  = z strictly between both neighbours of a row or column, > flying_jump from both and from their
//!             mean (a mixed foreground/background return): made invalid
//! invalid p = darkest (nearest) valid 8-neighbour's grey, else 255   (holes make no corners of their own)
//! level 1   = goodFeaturesToTrack(I_d, harris)                       (max_corners_l1)
//! level 2   = goodFeaturesToTrack(GaussianBlur(equalizeHist(I_d), σ), harris)   (max_corners_l2)
//! corner 3D = mean XYZ of the valid 3×3 pixels with z ≤ z_min(3×3) + foreground_jump   (none valid: dropped)
//! keep when height_min ≤ height(robot frame) ≤ height_max and the corner is ≥ border_margin px from the border
//! ```
//! Why the foreground mean rather than the bilinear value at the corner: a depth corner sits on a depth edge, where
//! an interpolated value mixes the object with the wall behind it (a flying point in neither). The front-most
//! surface is the object whose silhouette makes the corner, so its pixels are the corner's 3D position; averaging
//! them also divides the range noise by up to 3. The corners come from good-features-to-track at integer pixels, so
//! there is no sub-pixel position to interpolate at.

use super::params::TofParams;
use crate::error::{Error, Result};
use crate::sim::TofFrame;
use glam::DVec3;
use peregrine_kernels::features::{Corner, GfttParams, good_features_to_track};
use peregrine_kernels::filter::{gaussian_blur, gaussian_ksize_for_sigma};
use peregrine_kernels::hist::equalize_hist;
use peregrine_kernels::{Border, Depth, Image, ImageView};

/// A corner detector for one level: `(I_d, level, params) → corners`. The default is [`harris_corners`]; tests
/// and experiments may plug in another.
pub type CornerDetector = fn(ImageView<'_, u8>, u8, &TofParams) -> Result<Vec<Corner>>;

/// The method's detector: level 1 = good-features-to-track with the Harris response on `I_d`; level 2 = the same on
/// `GaussianBlur_σ(equalizeHist(I_d))` (REFLECT_101 border, OpenCV's 8-bit kernel size for σ).
pub fn harris_corners(grey: ImageView<'_, u8>, level: u8, p: &TofParams) -> Result<Vec<Corner>> {
    let max = if level == 1 { p.max_corners_l1 } else { p.max_corners_l2 };
    let gftt = GfttParams {
        max_corners: max as i32,
        quality_level: p.quality_level,
        min_distance: p.min_distance,
        block_size: p.block_size,
        gradient_size: p.gradient_size,
        use_harris: true,
        k: p.harris_k,
    };
    if level == 1 {
        return Ok(good_features_to_track(grey, None, &gftt)?);
    }
    let eq = equalize_hist(grey)?;
    let k = gaussian_ksize_for_sigma(p.sigma, Depth::U8);
    let f = gaussian_blur(eq.view(), (k, k), p.sigma, p.sigma, Border::Reflect101)?;
    Ok(good_features_to_track(f.view(), None, &gftt)?)
}

/// A corner with its 3D position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedCorner {
    /// 1 (on I_d) or 2 (on I_f).
    pub level: u8,
    /// Pixel column.
    pub u: f32,
    /// Pixel row.
    pub v: f32,
    /// Camera coordinates (x right, y up, z forward), metres.
    pub cam: DVec3,
    /// Robot-frame coordinates (X forward, Y left, Z up from the floor), metres.
    pub robot: DVec3,
}

/// Counts of what a frame's corner stage saw and dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStats {
    /// Pixels with invalid depth (including the non-finite ones).
    pub invalid_pixels: usize,
    /// Pixels with a NaN or infinite coordinate (skipped).
    pub nonfinite_pixels: usize,
    /// Corners found by the detector, per level.
    pub detected: [usize; 2],
    /// Pixels taken for flying pixels and made invalid.
    pub flying_pixels: usize,
    /// Corners dropped for lack of valid depth around them.
    pub dropped_invalid: usize,
    /// Corners dropped within `border_margin` of the image border.
    pub dropped_border: usize,
    /// Corners dropped by the height interval.
    pub dropped_height: usize,
}

/// The grey image `I_d` of a frame (module doc) and its validity mask, counting invalid and non-finite pixels.
pub fn depth_to_grey(frame: &TofFrame, p: &TofParams, stats: &mut FrameStats) -> Result<(Image<u8>, Vec<bool>)> {
    check_frame(frame)?;
    let (w, h) = (frame.width, frame.height);
    // z of every valid pixel, 0 where invalid (one pass over the XYZ buffer).
    let mut zs = vec![0f32; w * h];
    let mut grey = vec![0u8; w * h];
    let (zn, scale) = (p.z_near as f32, (255.0 / (p.z_far - p.z_near)) as f32);
    let mut nonfinite = 0;
    for ((q, z), g) in frame.xyz.chunks_exact(3).zip(zs.iter_mut()).zip(grey.iter_mut()) {
        if !(q[0].is_finite() && q[1].is_finite() && q[2].is_finite()) {
            nonfinite += 1;
        } else if q[2] > 0.0 {
            *z = q[2];
            *g = ((q[2] - zn) * scale + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
    stats.nonfinite_pixels = nonfinite;
    let mut valid: Vec<bool> = zs.iter().map(|&z| z > 0.0).collect();
    stats.invalid_pixels = valid.iter().filter(|&&v| !v).count();
    if stats.invalid_pixels == w * h {
        return Err(Error::AllInvalidDepth { what: "frame".into(), pixels: w * h });
    }
    // Flying pixels: strictly between both neighbours of a row or column pair, far from both, and off the line
    // through them (so a steep but smooth surface is kept). Invalid neighbours have z = 0 and never qualify.
    let j = p.flying_jump as f32;
    let between = |za: f32, zc: f32, zb: f32| {
        za > 0.0
            && zb > 0.0
            && (zc - za) * (zc - zb) < 0.0
            && (zc - za).abs() > j
            && (zc - zb).abs() > j
            && (za + zb - 2.0 * zc).abs() > j
    };
    let mut flying = Vec::new();
    for y in 1..h - 1 {
        let (up, row, down) = (&zs[(y - 1) * w..y * w], &zs[y * w..(y + 1) * w], &zs[(y + 1) * w..(y + 2) * w]);
        for x in 1..w - 1 {
            let zc = row[x];
            if zc > 0.0 && (between(row[x - 1], zc, row[x + 1]) || between(up[x], zc, down[x])) {
                flying.push(y * w + x);
            }
        }
    }
    stats.flying_pixels = flying.len();
    for i in flying {
        valid[i] = false;
    }
    // Holes take the nearest (darkest) valid neighbour, so an object's silhouette keeps its shape.
    let src = grey.clone();
    for y in 0..h {
        for x in 0..w {
            if valid[y * w + x] {
                continue;
            }
            let mut g = 255u8;
            for yy in y.saturating_sub(1)..(y + 2).min(h) {
                for xx in x.saturating_sub(1)..(x + 2).min(w) {
                    if valid[yy * w + xx] {
                        g = g.min(src[yy * w + xx]);
                    }
                }
            }
            grey[y * w + x] = g;
        }
    }
    Ok((Image::from_vec(w, h, grey)?, valid))
}

/// Refuses frames whose buffers do not match their declared size.
pub fn check_frame(frame: &TofFrame) -> Result<()> {
    let (w, h) = (frame.width, frame.height);
    if w < 8 || h < 8 || frame.xyz.len() != w * h * 3 {
        return Err(Error::FrameShape {
            what: "frame".into(),
            got: vec![h, w, frame.xyz.len() / (w * h).max(1)],
            expected: vec![h, w, 3],
        });
    }
    Ok(())
}

/// Foreground-mean 3D position of the corner at pixel `(u, v)` (module doc), or `None` without valid depth.
pub fn corner_point(frame: &TofFrame, valid: &[bool], u: usize, v: usize, jump: f64) -> Option<DVec3> {
    let (w, h) = (frame.width, frame.height);
    let at = |x: usize, y: usize| {
        let q = &frame.xyz[(y * w + x) * 3..(y * w + x) * 3 + 3];
        DVec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]))
    };
    let (y0, y1, x0, x1) = (v.saturating_sub(1), (v + 2).min(h), u.saturating_sub(1), (u + 2).min(w));
    let mut zmin = f64::INFINITY;
    for y in y0..y1 {
        for x in x0..x1 {
            if valid[y * w + x] {
                zmin = zmin.min(at(x, y).z);
            }
        }
    }
    if !zmin.is_finite() {
        return None;
    }
    let (mut sum, mut n) = (DVec3::ZERO, 0.0);
    for y in y0..y1 {
        for x in x0..x1 {
            if valid[y * w + x] && at(x, y).z <= zmin + jump {
                sum += at(x, y);
                n += 1.0;
            }
        }
    }
    Some(sum / n)
}

/// Steps 1–2 for one frame: the corners of both levels with their 3D positions, after the height filter.
pub fn detect_corners(frame: &TofFrame, p: &TofParams) -> Result<(Vec<ObservedCorner>, FrameStats)> {
    detect_corners_with(frame, p, harris_corners)
}

/// [`detect_corners`] with another per-level detector.
pub fn detect_corners_with(
    frame: &TofFrame,
    p: &TofParams,
    detector: CornerDetector,
) -> Result<(Vec<ObservedCorner>, FrameStats)> {
    p.validate()?;
    let mut stats = FrameStats::default();
    let (grey, valid) = depth_to_grey(frame, p, &mut stats)?;
    let mut out = Vec::new();
    let mut levels = Vec::with_capacity(2);
    for (level, max) in [(1u8, p.max_corners_l1), (2u8, p.max_corners_l2)] {
        if max > 0 {
            levels.push((level, detector(grey.view(), level, p)?));
        }
    }
    for (level, corners) in levels {
        stats.detected[usize::from(level - 1)] = corners.len();
        for c in corners {
            let (u, v) = (c.x.round().max(0.0) as usize, c.y.round().max(0.0) as usize);
            let m = p.border_margin;
            if u < m || v < m || u + m >= frame.width || v + m >= frame.height {
                stats.dropped_border += 1;
                continue;
            }
            if u >= frame.width || v >= frame.height {
                stats.dropped_invalid += 1;
                continue;
            }
            let Some(cam) = corner_point(frame, &valid, u, v, p.foreground_jump) else {
                stats.dropped_invalid += 1;
                continue;
            };
            let robot = p.mounting.cam_to_robot(cam);
            if robot.z < p.height_min || robot.z > p.height_max {
                stats.dropped_height += 1;
                continue;
            }
            out.push(ObservedCorner { level, u: c.x, v: c.y, cam, robot });
        }
    }
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) -> TofFrame {
        let mut xyz = Vec::new();
        for y in 0..h {
            for x in 0..w {
                xyz.extend_from_slice(&f(x, y));
            }
        }
        TofFrame { width: w, height: h, xyz, amplitude: vec![0.0; w * h] }
    }

    #[test]
    fn grey_map_is_linear_and_fills_holes() {
        let p = TofParams::default();
        let f = frame(10, 8, |x, _| if x == 3 { [f32::NAN, 0.0, 1.0] } else { [0.0, 0.0, 0.3 + 0.47 * x as f32] });
        let mut st = FrameStats::default();
        let (g, valid) = depth_to_grey(&f, &p, &mut st).unwrap();
        assert_eq!((st.nonfinite_pixels, st.invalid_pixels), (8, 8));
        assert!(!valid[3]);
        // 0.3 + 0.47 x maps to 255 · 0.47 x / 4.7 = 25.5 x (rounded).
        assert_eq!(g.get(0, 0), Some(0));
        assert_eq!(g.get(2, 0), Some(51));
        // The hole takes its darkest valid neighbour; the ramp is steep (0.47 m a pixel) but straight: not flying.
        assert_eq!(g.get(3, 0), Some(51));
        assert_eq!(st.flying_pixels, 0);
        // A pixel half-way between a near and a far plane is flying.
        let fly = frame(10, 8, |x, _| {
            [
                0.0,
                0.0,
                if x < 5 {
                    1.0
                } else if x == 5 {
                    1.8
                } else {
                    3.0
                },
            ]
        });
        let (_, valid) = depth_to_grey(&fly, &p, &mut st).unwrap();
        // Rows 0 and 7 are not tested (the border rows lack a column pair): 6 of the 8 pixels of column 5.
        assert_eq!(st.flying_pixels, 6);
        assert!(!valid[10 + 5] && valid[10 + 4] && valid[10 + 6]);
        let dead = frame(10, 8, |_, _| [0.0, 0.0, 0.0]);
        assert!(matches!(depth_to_grey(&dead, &p, &mut st), Err(Error::AllInvalidDepth { .. })));
        let bad = TofFrame { xyz: vec![0.0; 5], ..dead };
        assert!(matches!(check_frame(&bad), Err(Error::FrameShape { .. })));
    }

    #[test]
    fn corner_point_takes_the_foreground() {
        // Left half at z = 1, right half at z = 3: the corner at the edge takes the z = 1 side only.
        let f = frame(10, 8, |x, y| if x < 5 { [x as f32, y as f32, 1.0] } else { [x as f32, y as f32, 3.0] });
        let valid = vec![true; 80];
        let q = corner_point(&f, &valid, 5, 4, 0.05).unwrap();
        assert_eq!(q, DVec3::new(4.0, 4.0, 1.0));
        assert!(corner_point(&f, &[false; 80], 5, 4, 0.05).is_none());
    }
}
