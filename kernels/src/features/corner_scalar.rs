//! The scalar oracle of the corner responses: every stage separately, on whole images, in f64.
//!
//! ```text
//! Dx = scale · (deriv_x ⊗ smooth_y) ∗ src,  Dy = scale · (smooth_x ⊗ deriv_y) ∗ src     (border on src)
//! P  = (Dx², Dx·Dy, Dy²)
//! S  = unnormalized block×block box sum of P                                          (border on P; 0 if constant)
//! R  = response(S)
//! ```
//! Deliberately plain: direct 2-D index arithmetic through [`Border::index`], no rings, no SIMD.

use super::corner::{CornerInput, CornerSpec, Response};
use crate::{Border, Image, ImageView, Pixel};

/// Reads `src` at `(x, y)` with the border rule, as f64.
fn at<T: Pixel>(src: &ImageView<'_, T>, border: Border, x: isize, y: isize) -> f64 {
    match (border.index(x, src.width()), border.index(y, src.height())) {
        (Some(xi), Some(yi)) => src.row(yi)[xi].to_f64(),
        _ => border.value(),
    }
}

/// The f64 Sobel pair `(Dx, Dy)` at every pixel, row-major.
pub(crate) fn gradients<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Vec<(f64, f64)> {
    let (w, h) = src.size();
    let s = &spec.taps.smooth;
    let d = &spec.taps.deriv;
    let (rs, rd) = ((s.len() / 2) as isize, (d.len() / 2) as isize);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let mut gx = 0.0;
            for (j, &dj) in d.iter().enumerate() {
                for (i, &si) in s.iter().enumerate() {
                    gx +=
                        f64::from(dj) * f64::from(si) * at(&src, spec.border, x + j as isize - rd, y + i as isize - rs);
                }
            }
            let mut gy = 0.0;
            for (j, &sj) in s.iter().enumerate() {
                for (i, &di) in d.iter().enumerate() {
                    gy +=
                        f64::from(sj) * f64::from(di) * at(&src, spec.border, x + j as isize - rs, y + i as isize - rd);
                }
            }
            out.push((gx * spec.scale, gy * spec.scale));
        }
    }
    out
}

/// The f64 block sums `(A, B, C)` at every pixel, row-major.
pub(crate) fn block_sums<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Vec<[f64; 3]> {
    let (w, h) = src.size();
    let g = gradients(src, spec);
    let prod: Vec<[f64; 3]> = g.iter().map(|&(dx, dy)| [dx * dx, dx * dy, dy * dy]).collect();
    let anchor = (spec.block / 2) as isize;
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let mut acc = [0.0; 3];
            for i in 0..spec.block as isize {
                for j in 0..spec.block as isize {
                    let (px, py) = (x - anchor + j, y - anchor + i);
                    if let (Some(xi), Some(yi)) = (spec.border.index(px, w), spec.border.index(py, h)) {
                        let p = prod[yi * w + xi];
                        for c in 0..3 {
                            acc[c] += p[c];
                        }
                    }
                }
            }
            out.push(acc);
        }
    }
    out
}

/// The response formula in f64.
pub(crate) fn respond(r: Response, [a, b, c]: [f64; 3]) -> f64 {
    match r {
        Response::Harris(k) => a * c - b * b - f64::from(k) * (a + c) * (a + c),
        Response::MinEig => {
            let (a, c) = (a * 0.5, c * 0.5);
            (a + c) - ((a - c) * (a - c) + b * b).sqrt()
        }
    }
}

/// The oracle response image.
pub(crate) fn response<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Image<f32> {
    let (w, h) = src.size();
    let data = block_sums(src, spec).into_iter().map(|s| respond(spec.response, s) as f32).collect();
    Image::from_vec(w, h, data).expect("w·h values")
}
