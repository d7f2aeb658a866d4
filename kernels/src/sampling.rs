//! What the RANSAC loops of the crate share (`geometry::solve_pnp_ransac`, `homography::find_homography`): a small
//! seeded generator and OpenCV's adaptive iteration count.
//!
//! ```text
//! SplitMix64: s += 0x9E3779B97F4A7C15; z = mix(s)            (Steele, Lea & Flood's finaliser)
//! ransac_iterations(p, ε, m, max) = ⌈log(1 − p) / log(1 − (1 − ε)^m)⌉, capped by max   (RANSACUpdateNumIters)
//! ```

/// SplitMix64: small, seeded, good enough for drawing RANSAC samples.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// OpenCV's `RANSACUpdateNumIters`: the samples of `sample_size` points needed to draw one all-inlier sample with
/// probability `confidence` when a share `outlier_ratio` of the points are outliers, capped by `max`.
pub(crate) fn ransac_iterations(confidence: f64, outlier_ratio: f64, sample_size: i32, max: usize) -> usize {
    let p = confidence.clamp(0.0, 1.0);
    let ep = outlier_ratio.clamp(0.0, 1.0);
    let num = (1.0 - p).max(f64::MIN_POSITIVE).ln();
    let denom = 1.0 - (1.0 - ep).powi(sample_size);
    if denom < f64::MIN_POSITIVE {
        return 0;
    }
    let denom = denom.ln();
    if denom >= 0.0 || -num >= max as f64 * -denom { max } else { (num / denom).round() as usize }
}
