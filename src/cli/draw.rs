//! Tiny drawing helpers for corner overlays: an RGB copy of a grey image with a cross and a circle per point.
//!
//! ```text
//! rgb = grey replicated to R, G, B
//! for each point p: round p to the nearest pixel; draw a 9-pixel cross and a circle of radius 4 around it
//! ```
//! Pixels that fall outside the image are skipped, so points near an edge are drawn partially.

use std::path::Path;

use peregrine::{Error, Image};

/// An 8-bit RGB canvas.
pub struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas showing the grey image `img`.
    pub fn from_gray(img: &Image<u8>) -> Self {
        let rgb = img.as_slice().iter().flat_map(|&v| [v, v, v]).collect();
        Canvas { width: img.width(), height: img.height(), rgb }
    }

    /// Sets pixel (x, y) if it lies inside the canvas.
    pub fn put(&mut self, x: i64, y: i64, color: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&color);
        }
    }

    /// A cross with arms of `arm` pixels centred on (x, y).
    pub fn cross(&mut self, x: f32, y: f32, arm: i64, color: [u8; 3]) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        for d in -arm..=arm {
            self.put(cx + d, cy, color);
            self.put(cx, cy + d, color);
        }
    }

    /// A one-pixel circle of radius `r` centred on (x, y) (midpoint algorithm).
    pub fn circle(&mut self, x: f32, y: f32, r: i64, color: [u8; 3]) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        let (mut dx, mut dy, mut err) = (r, 0i64, 1 - r);
        while dx >= dy {
            for (px, py) in [(dx, dy), (dy, dx), (-dy, dx), (-dx, dy), (-dx, -dy), (-dy, -dx), (dy, -dx), (dx, -dy)] {
                self.put(cx + px, cy + py, color);
            }
            dy += 1;
            if err < 0 {
                err += 2 * dy + 1;
            } else {
                dx -= 1;
                err += 2 * (dy - dx) + 1;
            }
        }
    }

    /// A one-pixel line from (x0, y0) to (x1, y1) (DDA; parts outside the canvas are skipped). Non-finite ends draw
    /// nothing.
    pub fn line(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, color: [u8; 3]) {
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        // At most 4096 steps: a track that leaves the image by more than that is clipped in length, not drawn forever.
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().clamp(1.0, 4096.0) as i64;
        for i in 0..=steps {
            let t = i as f32 / steps as f32;
            let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
            self.put(x.round() as i64, y.round() as i64, color);
        }
    }

    /// An arrow from (x0, y0) to (x1, y1): the line and two 30° barbs of a quarter of its length (3 to 8 px).
    pub fn arrow(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, color: [u8; 3]) {
        self.line(x0, y0, x1, y1, color);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len = dx.hypot(dy);
        if !(len.is_finite() && len > 0.5) {
            return;
        }
        let barb = (len * 0.25).clamp(3.0, 8.0);
        let (ux, uy) = (dx / len, dy / len);
        let (c, s) = (0.866_025_4_f32, 0.5_f32);
        for sign in [1.0f32, -1.0] {
            let bx = -(ux * c - uy * s * sign);
            let by = -(uy * c + ux * s * sign);
            self.line(x1, y1, x1 + bx * barb, y1 + by * barb, color);
        }
    }

    /// Marks every point with a cross and a circle.
    pub fn mark_points(&mut self, points: &[(f32, f32)], color: [u8; 3]) {
        for &(x, y) in points {
            if x.is_finite() && y.is_finite() {
                self.circle(x, y, 4, color);
                self.cross(x, y, 2, color);
            }
        }
    }

    /// The RGB bytes, row-major.
    #[cfg(test)]
    pub fn as_rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// Writes the canvas as an RGB PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), Error> {
        let decode = |reason: String| Error::Decode { path: path.to_path_buf(), reason };
        let buf = image::RgbImage::from_raw(self.width as u32, self.height as u32, self.rgb.clone())
            .ok_or_else(|| decode("canvas size does not match its buffer".into()))?;
        buf.save_with_format(path, image::ImageFormat::Png).map_err(|e| decode(format!("cannot write PNG: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_stay_inside_and_colour_the_centre() {
        let img = Image::filled(10, 8, 50u8);
        let mut c = Canvas::from_gray(&img);
        c.mark_points(&[(0.2, 0.4), (9.0, 7.0), (f32::NAN, 1.0)], [255, 0, 0]);
        assert_eq!(&c.as_rgb()[0..3], &[255, 0, 0]);
        let last = (7 * 10 + 9) * 3;
        assert_eq!(&c.as_rgb()[last..last + 3], &[255, 0, 0]);
        // A pixel far from both points keeps its grey value.
        let mid = (4 * 10 + 5) * 3;
        assert_eq!(&c.as_rgb()[mid..mid + 3], &[50, 50, 50]);
    }
}
