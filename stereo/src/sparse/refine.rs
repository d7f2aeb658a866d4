//! Sub-pixel refinement: 1-D Lucas–Kanade (Gauss–Newton) on the horizontal shift, with a gain and an offset
//! eliminated in closed form at each step (variable projection), so that it maximises a weighted ZNCC.
//!
//! ```text
//! model   L(x + i, y + j) ≈ a · R(x + i − d, y + j) + b        (i, j in −r..=r, R bilinear)
//! weights w_ij = exp(−(i² + j²) / (2 σ²)),  σ = r / 2
//! repeat: sample R and the x-derivative G of its interpolant at x + i − d; centre L, R, G by their weighted means (-> b)
//!         a = Σ w L R / Σ w R²  (a <= 0: fail);  e = L − a R;  J = −a G
//!         δ = Σ w J e / Σ w J²;  d += δ
//!         until |δ| < 1e-3 px or 20 steps; fail when d leaves d0 ± 1.5, the window leaves the image, or no
//!         convergence
//! score   weighted ZNCC of L and R(· − d) at the final d
//! halves  the same weighted ZNCC over the left, right, top and bottom half windows (centre line included), each
//!         re-centred on its own weighted means (NaN for a half without texture)
//! ```
//! Solving for (d, a, b) jointly oscillates where the window cannot be fitted exactly (a slanted surface, a
//! rough texture): the gain absorbs part of the misalignment at each step. With a and b at their optimum for the
//! current d, the step is a Gauss–Newton step on the ZNCC cost itself and converges in a few iterations.

use peregrine_kernels::ImageView;

/// Largest distance from the integer start the iteration may wander before it is called diverged (px).
const MAX_WANDER: f64 = 1.5;
/// Convergence: stop when the disparity step is below this (px).
const STEP_TOL: f64 = 1e-3;
/// Gauss–Newton steps at most.
const MAX_STEPS: usize = 20;

/// Bilinear sample of `img` at (u, v); the caller guarantees 0 ≤ u ≤ w − 1 and 0 ≤ v ≤ h − 1 (the value part of
/// [`bilinear_dx`], whose clamped right column makes u = w − 1 valid for the value).
#[inline]
fn bilinear(img: &ImageView<'_, u8>, u: f64, v: f64) -> f64 {
    bilinear_dx(img, u, v).0
}

/// Bilinear sample of `img` at (u, v) and its exact derivative along x (that of the interpolant, constant between
/// pixel columns); the caller guarantees 0 ≤ u < w − 1 and 0 ≤ v ≤ h − 1.
#[inline]
fn bilinear_dx(img: &ImageView<'_, u8>, u: f64, v: f64) -> (f64, f64) {
    let (x0, y0) = (u.floor(), v.floor());
    let (fx, fy) = (u - x0, v - y0);
    let (x0, y0) = (x0 as usize, y0 as usize);
    let x1 = (x0 + 1).min(img.width() - 1);
    let y1 = (y0 + 1).min(img.height() - 1);
    let r0 = img.row(y0);
    let r1 = img.row(y1);
    let g0 = f64::from(r0[x1]) - f64::from(r0[x0]);
    let g1 = f64::from(r1[x1]) - f64::from(r1[x0]);
    let top = f64::from(r0[x0]) + fx * g0;
    let bot = f64::from(r1[x0]) + fx * g1;
    (top + fy * (bot - top), g0 + fy * (g1 - g0))
}

/// Gaussian weights of a (2r + 1)² window, row-major, σ = r / 2, normalised to sum 1.
pub(super) fn gaussian_weights(r: usize) -> Vec<f64> {
    let s = (r as f64 / 2.0).max(0.5);
    let k = -0.5 / (s * s);
    let ri = r as i64;
    let w: Vec<f64> = (-ri..=ri).flat_map(|j| (-ri..=ri).map(move |i| (k * (i * i + j * j) as f64).exp())).collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|v| v / sum).collect()
}

/// Subtracts the weighted mean (weights sum to 1).
fn centre(v: &mut [f64], w: &[f64]) {
    let m: f64 = v.iter().zip(w).map(|(a, b)| a * b).sum();
    for x in v.iter_mut() {
        *x -= m;
    }
}

/// Refines the disparity of the left point (x, y) (sub-pixel) from the integer `d0`; returns the disparity, the
/// weighted ZNCC at the final `d` and that of the four half windows, or `None` when a window leaves its image, has no texture, correlates
/// negatively, or the iteration diverges or does not converge.
pub(super) fn refine(
    left: &ImageView<'_, u8>,
    right: &ImageView<'_, u8>,
    (x, y): (f64, f64),
    d0: f64,
    r: usize,
    wts: &[f64],
) -> Option<Refined> {
    let (w, h) = left.size();
    let rf = r as f64;
    if x - rf < 0.0 || y - rf < 0.0 || x + rf > (w - 1) as f64 || y + rf > (h - 1) as f64 {
        return None;
    }
    let side = 2 * r + 1;
    let mut lw = Vec::with_capacity(side * side);
    for j in 0..side {
        for i in 0..side {
            lw.push(bilinear(left, x - rf + i as f64, y - rf + j as f64));
        }
    }
    centre(&mut lw, wts);
    let ll: f64 = lw.iter().zip(wts).map(|(v, k)| k * v * v).sum();
    if ll <= 1e-9 {
        return None;
    }
    let mut rw = vec![0.0f64; side * side];
    let mut gw = vec![0.0f64; side * side];
    let mut d = d0;
    let mut converged = false;
    for _ in 0..MAX_STEPS {
        // Right samples at u = x + i − d and the interpolant's x-derivative there: 0 ≤ u < w − 1.
        if x - rf - d < 0.0 || x + rf - d >= (w - 1) as f64 {
            return None;
        }
        for j in 0..side {
            let v = y - rf + j as f64;
            for i in 0..side {
                (rw[j * side + i], gw[j * side + i]) = bilinear_dx(right, x - rf + i as f64 - d, v);
            }
        }
        centre(&mut rw, wts);
        centre(&mut gw, wts);
        let (mut lr, mut rr) = (0.0f64, 0.0f64);
        for ((l, r), k) in lw.iter().zip(&rw).zip(wts) {
            lr += k * l * r;
            rr += k * r * r;
        }
        if rr <= 1e-9 || lr <= 0.0 {
            return None;
        }
        let a = lr / rr;
        // e = L − a R,  J = ∂(a R(x + i − d))/∂d = −a G.
        let (mut jj, mut je) = (0.0f64, 0.0f64);
        for (((l, r), g), k) in lw.iter().zip(&rw).zip(&gw).zip(wts) {
            let jac = -a * g;
            jj += k * jac * jac;
            je += k * jac * (l - a * r);
        }
        if jj <= 1e-12 {
            return None;
        }
        let step = je / jj;
        d += step;
        if !d.is_finite() || (d - d0).abs() > MAX_WANDER {
            return None;
        }
        if step.abs() < STEP_TOL {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    // Score at the final d (re-sampled: the loop's last samples are one step behind).
    if x - rf - d < 0.0 || x + rf - d > (w - 1) as f64 {
        return None;
    }
    for j in 0..side {
        for i in 0..side {
            rw[j * side + i] = bilinear(right, x - rf + i as f64 - d, y - rf + j as f64);
        }
    }
    centre(&mut rw, wts);
    let (mut lr, mut rr) = (0.0f64, 0.0f64);
    for ((l, r), k) in lw.iter().zip(&rw).zip(wts) {
        lr += k * l * r;
        rr += k * r * r;
    }
    if rr <= 1e-9 {
        return None;
    }
    // Half windows: columns i <= 0, i >= 0, rows j <= 0, j >= 0 (relative to the centre).
    let halves = [
        half_zncc(&lw, &rw, wts, side, |i, _| i <= r),
        half_zncc(&lw, &rw, wts, side, |i, _| i >= r),
        half_zncc(&lw, &rw, wts, side, |_, j| j <= r),
        half_zncc(&lw, &rw, wts, side, |_, j| j >= r),
    ];
    Some(Refined { d, score: lr / (ll * rr).sqrt(), halves })
}

/// The result of [`refine`].
pub(super) struct Refined {
    /// Refined disparity.
    pub d: f64,
    /// Weighted ZNCC of the whole window at `d`.
    pub score: f64,
    /// Weighted ZNCC at `d` of the left, right, top and bottom half windows (centre line included); NaN for a
    /// half without texture in either image.
    pub halves: [f64; 4],
}

/// Weighted ZNCC over the window samples (column i, row j) that `keep` selects, each side re-centred on its own
/// weighted mean; NaN when either side is flat there.
fn half_zncc(l: &[f64], r: &[f64], w: &[f64], side: usize, keep: impl Fn(usize, usize) -> bool) -> f64 {
    let (mut sw, mut sl, mut sr, mut sll, mut srr, mut slr) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    for j in 0..side {
        for i in 0..side {
            if !keep(i, j) {
                continue;
            }
            let k = j * side + i;
            let (a, b, q) = (l[k], r[k], w[k]);
            sw += q;
            sl += q * a;
            sr += q * b;
            sll += q * a * a;
            srr += q * b * b;
            slr += q * a * b;
        }
    }
    let (ml, mr) = (sl / sw, sr / sw);
    let (cll, crr, clr) = (sll / sw - ml * ml, srr / sw - mr * mr, slr / sw - ml * mr);
    if cll <= 1e-6 || crr <= 1e-6 { f64::NAN } else { clr / (cll * crr).sqrt() }
}
