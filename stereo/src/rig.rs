//! A rectified stereo rig: shared intrinsics, baseline, the reprojection matrix Q, depth ↔ disparity.
//!
//! ```text
//! rectified pair, left camera K = [[f, 0, cx], [0, f, cy], [0, 0, 1]], right principal point cx' = cx + doffs
//! disparity d = x_left - x_right;   depth Z = f · B / (d + doffs)          (doffs = cx' - cx, Middlebury's term)
//! Q = [[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, -1/Tx, (cx - cx')/Tx]],  Tx = -B
//!     so [X Y Z W]ᵀ = Q [x y d 1]ᵀ gives Z/W = f·B / (d + doffs)          (OpenCV stereoRectify's Q)
//! ```
//! JSON form (`StereoRig::from_json`): `{"f": 994.978, "cx": 370.0, "cy": 250.0, "baseline": 193.001, "doffs": 31.086}`
//! (`doffs` optional, default 0; the baseline's unit is the depth's unit).

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// A rectified stereo rig (pixels; the baseline's unit is the unit of the depths it yields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StereoRig {
    /// Focal length in pixels (both cameras, both axes).
    pub f: f64,
    /// Left principal point, x.
    pub cx: f64,
    /// Principal point, y (shared after rectification).
    pub cy: f64,
    /// Distance between the optical centres (> 0).
    pub baseline: f64,
    /// Right principal point x minus left principal point x (Middlebury `doffs`; 0 for a standard rectification).
    #[serde(default)]
    pub doffs: f64,
}

fn bad(name: &'static str, v: f64, reason: &'static str) -> Error {
    Error::InvalidParameter { what: "StereoRig", name, value: v.to_string(), reason }
}

impl StereoRig {
    /// A rig; errors for a non-finite value or a non-positive focal length or baseline.
    ///
    /// ```
    /// use peregrine_stereo::rig::StereoRig;
    /// let rig = StereoRig::new(994.978, 370.0, 250.0, 193.001, 31.086).unwrap();
    /// let z = rig.depth(40.0).unwrap();
    /// assert!((rig.disparity(z).unwrap() - 40.0).abs() < 1e-9);
    /// ```
    pub fn new(f: f64, cx: f64, cy: f64, baseline: f64, doffs: f64) -> Result<Self> {
        let r = StereoRig { f, cx, cy, baseline, doffs };
        r.check()?;
        Ok(r)
    }

    fn check(&self) -> Result<()> {
        for (n, v) in
            [("f", self.f), ("cx", self.cx), ("cy", self.cy), ("baseline", self.baseline), ("doffs", self.doffs)]
        {
            if !v.is_finite() {
                return Err(bad(n, v, "must be finite"));
            }
        }
        if self.f <= 0.0 {
            return Err(bad("f", self.f, "must be positive"));
        }
        if self.baseline <= 0.0 {
            return Err(bad("baseline", self.baseline, "must be positive"));
        }
        Ok(())
    }

    /// Reads a rig from JSON text (see the module doc).
    pub fn from_json(text: &str) -> Result<Self> {
        let r: StereoRig = serde_json::from_str(text).map_err(|e| Error::InvalidParameter {
            what: "StereoRig::from_json",
            name: "json",
            value: e.to_string(),
            reason: "not a rig object {f, cx, cy, baseline, doffs?}",
        })?;
        r.check()?;
        Ok(r)
    }

    /// Depth `f·B / (d + doffs)` of a disparity in pixels; error when `d + doffs <= 0` or `d` is not finite.
    pub fn depth(&self, disparity: f64) -> Result<f64> {
        let den = disparity + self.doffs;
        if !disparity.is_finite() || den <= 0.0 {
            return Err(bad("disparity", disparity, "disparity + doffs must be positive and finite"));
        }
        Ok(self.f * self.baseline / den)
    }

    /// Disparity `f·B / Z − doffs` of a depth; error when `Z <= 0` or not finite.
    pub fn disparity(&self, depth: f64) -> Result<f64> {
        if !depth.is_finite() || depth <= 0.0 {
            return Err(bad("depth", depth, "must be positive and finite"));
        }
        Ok(self.f * self.baseline / depth - self.doffs)
    }

    /// OpenCV's 4×4 reprojection matrix Q (row-major), as `stereoRectify` returns for this rig.
    pub fn q_matrix(&self) -> [[f64; 4]; 4] {
        let tx = -self.baseline;
        let cx2 = self.cx + self.doffs;
        [
            [1.0, 0.0, 0.0, -self.cx],
            [0.0, 1.0, 0.0, -self.cy],
            [0.0, 0.0, 0.0, self.f],
            [0.0, 0.0, -1.0 / tx, (self.cx - cx2) / tx],
        ]
    }

    /// The 3D point (left camera frame) of pixel `(x, y)` with disparity `d` (pixels).
    pub fn point(&self, x: f64, y: f64, d: f64) -> Result<[f64; 3]> {
        let z = self.depth(d)?;
        Ok([(x - self.cx) * z / self.f, (y - self.cy) * z / self.f, z])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_matches_depth() {
        let r = StereoRig::new(994.978, 370.0, 250.0, 193.001, 31.086).unwrap();
        let q = r.q_matrix();
        let (x, y, d) = (100.0, 40.0, 37.5);
        let v: Vec<f64> = q.iter().map(|row| row[0] * x + row[1] * y + row[2] * d + row[3]).collect();
        let p = r.point(x, y, d).unwrap();
        for k in 0..3 {
            assert!((v[k] / v[3] - p[k]).abs() < 1e-9 * p[2], "{k}: {} vs {}", v[k] / v[3], p[k]);
        }
    }

    #[test]
    fn json_and_bad_input() {
        let r = StereoRig::from_json(r#"{"f": 994.978, "cx": 370, "cy": 250, "baseline": 193.001, "doffs": 31.086}"#)
            .unwrap();
        assert_eq!(r.doffs, 31.086);
        assert!(StereoRig::from_json(r#"{"f": -1, "cx": 0, "cy": 0, "baseline": 1}"#).is_err());
        assert!(StereoRig::from_json("{").is_err());
        assert!(r.depth(-40.0).is_err());
        assert!(r.depth(f64::NAN).is_err());
        assert!(r.disparity(0.0).is_err());
        assert!(StereoRig::new(1.0, 0.0, 0.0, 0.0, 0.0).is_err());
    }
}
