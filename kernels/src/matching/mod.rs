//! Brute-force descriptor matching: OpenCV 5.1's `cv::BFMatcher` (`match`, `knnMatch`, `crossCheck`) with the L2
//! and L1 norms on f32 descriptors and the Hamming norm on u8 descriptors, plus Lowe's ratio test.
//!
//! ```text
//! descriptors: one per row of an ImageView (width = descriptor length, height = count)
//! knn_match(q, t, k):  for each query row i: the k train rows j with the smallest d(qᵢ, tⱼ), ascending
//!     L2: d = sqrt(Σ (q − t)²)    L1: d = Σ |q − t|    Hamming: d = popcount(q XOR t)
//!     ties: a candidate enters only if strictly below the current k-th, after equal entries (lower train index first)
//! match_(q, t) = knn_match(q, t, 1) flattened (every query has a match when the train set is not empty)
//! cross-check (BFMatcher(crossCheck = true).match):
//!     fwd[i] = nearest train of query i, bwd[j] = nearest query of train j (lowest index on ties, both ways)
//!     output (i, fwd[i], d) for the queries with bwd[fwd[i]] == i           (mutual nearest neighbours)
//! ratio_test(knn, r): keep the first match of each list of ≥ 2 with d₀ < r·d₁ (compared in f64, as Python does)
//! ```
//!
//! **Cross-check semantics.** OpenCV 5.1 keeps a pair when each side is the other's nearest neighbour (with the
//! tie rule below applied in both directions). Checked against cv2 5.1.0 on SIFT descriptors of real photographs:
//! the older rule of OpenCV 3.x (a query keeps the closest of the train rows that chose it) gives 241 pairs where
//! cv2 gives 215, and the mutual rule gives cv2's 215 exactly (goldens `bf_cross_check/*`).
//!
//! **Ties.** OpenCV scans the train rows in order and inserts a candidate only if it is strictly closer than the
//! current k-th, placing it after equal distances: on ties the lower train index comes first. Verified on cv2 5.1.0
//! with random u8 descriptors under Hamming, where ties are frequent (goldens `bf_knn_match/hamming_*`).
//!
//! **Arithmetic.** Distances are accumulated in f32 (`dist.rs`: SIMD tiles of 4 queries × 4 trains); the square
//! root is taken before the comparison, like OpenCV, so that two squared distances that round to the same root
//! tie exactly as they do there. SIFT descriptors hold integers below 256, so every squared sum is an exact
//! integer below 2²⁴ and the distances equal OpenCV's bit for bit; for general floats the summation order
//! differs (tolerance 1e-4 relative on distances, same neighbours unless two distances are that close). AVX2 builds
//! sum such integer descriptors (every value an integer, spread small enough that every sum is exact in f32)
//! exactly in i16/i32 instead: the same distances, bit for bit, as the f32 paths give them.
//!
//! **Parallelism.** Queries are split into bands of 32 on the rayon pool; each query's candidates are visited in
//! increasing train order whatever the band, so results do not depend on the thread count.

mod dist;
#[cfg(test)]
mod tests;

use crate::error::{Error, Result};
use crate::image::ImageView;
use crate::simd::{self, SimdLevel};

/// A distance norm (OpenCV's `NORM_L2`, `NORM_L1`, `NORM_HAMMING`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Norm {
    /// Euclidean distance `sqrt(Σ (a − b)²)` (OpenCV's default for float descriptors).
    #[default]
    L2,
    /// Manhattan distance `Σ |a − b|`.
    L1,
    /// Number of differing bits (u8 descriptors only, e.g. ORB or BRIEF).
    Hamming,
}

/// One match (OpenCV's `DMatch` without the image index).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DMatch {
    /// Row of the query descriptor.
    pub query: usize,
    /// Row of the train descriptor.
    pub train: usize,
    /// Distance under the matcher's norm.
    pub distance: f32,
}

/// A descriptor element type the matcher accepts: `f32` (L2, L1) or `u8` (Hamming, and L2/L1 on the values).
pub trait Descriptor: crate::image::Pixel + Sync {
    #[doc(hidden)]
    fn knn(q: ImageView<'_, Self>, t: ImageView<'_, Self>, k: usize, norm: Norm) -> Result<Vec<Vec<DMatch>>>;
}

impl Descriptor for f32 {
    fn knn(q: ImageView<'_, f32>, t: ImageView<'_, f32>, k: usize, norm: Norm) -> Result<Vec<Vec<DMatch>>> {
        if norm == Norm::Hamming {
            return Err(Error::invalid(WHAT, "norm", "Hamming", "the Hamming norm needs u8 descriptors"));
        }
        for (name, v) in [("query", &q), ("train", &t)] {
            for (i, row) in v.rows().enumerate() {
                if let Some(c) = row.iter().position(|x| !x.is_finite()) {
                    return Err(Error::NonFinite {
                        what: WHAT,
                        name: format!("{name} descriptor {i}, element {c}"),
                        value: f64::from(row[c]),
                    });
                }
            }
        }
        Ok(knn_f32_rows(q, t, k, norm))
    }
}

impl Descriptor for u8 {
    fn knn(q: ImageView<'_, u8>, t: ImageView<'_, u8>, k: usize, norm: Norm) -> Result<Vec<Vec<DMatch>>> {
        if norm != Norm::Hamming {
            // Integers below 256: the f32 sums are exact, as OpenCV's are for u8 under L1/L2.
            let qf = q.to_image().map(f32::from);
            let tf = t.to_image().map(f32::from);
            return Ok(knn_f32_rows(qf.view(), tf.view(), k, norm));
        }
        let words = q.width().div_ceil(8);
        let pack = |v: ImageView<'_, u8>| -> Vec<u64> {
            let mut out = vec![0u64; v.height() * words];
            for (i, row) in v.rows().enumerate() {
                for (c, chunk) in row.chunks(8).enumerate() {
                    let mut b = [0u8; 8];
                    b[..chunk.len()].copy_from_slice(chunk);
                    out[i * words + c] = u64::from_le_bytes(b);
                }
            }
            out
        };
        let (pq, pt) = (pack(q), pack(t));
        let best = dist::knn_hamming(&pq, &pt, words, q.height(), t.height(), k);
        Ok(best.into_iter().enumerate().map(|(i, b)| b.into_matches(i)).collect())
    }
}

const WHAT: &str = "bf_matcher";

fn knn_f32_rows(q: ImageView<'_, f32>, t: ImageView<'_, f32>, k: usize, norm: Norm) -> Vec<Vec<DMatch>> {
    let (nq, nt, w) = (q.height(), t.height(), q.width());
    let best = if simd::level() == SimdLevel::Scalar {
        let pack = |v: ImageView<'_, f32>| v.rows().flatten().copied().collect::<Vec<f32>>();
        dist::knn_scalar_f32(&pack(q), &pack(t), w, k, norm)
    } else if let Some(best) = dist::knn_exact_int(q, t, k, norm) {
        best
    } else {
        let wp = w.div_ceil(dist::LANES) * dist::LANES;
        let pack = |v: ImageView<'_, f32>| {
            let rows = v.height().div_ceil(dist::ROW_MULTIPLE) * dist::ROW_MULTIPLE;
            let mut out = vec![0f32; rows * wp];
            for (i, row) in v.rows().enumerate() {
                out[i * wp..i * wp + w].copy_from_slice(row);
            }
            out
        };
        dist::knn_simd_f32(&pack(q), &pack(t), wp, nq, nt, k, norm)
    };
    best.into_iter().enumerate().map(|(i, b)| b.into_matches(i)).collect()
}

/// A brute-force matcher (OpenCV's `cv::BFMatcher`). `Default` = `BFMatcher()`: L2, no cross-check.
///
/// ```
/// use peregrine_kernels::ImageView;
/// use peregrine_kernels::matching::{BfMatcher, Norm};
/// let q = [0.0f32, 0.0, 10.0, 10.0];
/// let t = [9.0f32, 9.0, 1.0, 0.0, 50.0, 50.0];
/// let m = BfMatcher::new(Norm::L2, false);
/// let knn = m.knn_match(ImageView::from_slice(&q, 2, 2)?, ImageView::from_slice(&t, 2, 3)?, 2)?;
/// assert_eq!((knn[0][0].train, knn[0][0].distance), (1, 1.0));
/// assert_eq!(knn[1][0].train, 0);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BfMatcher {
    /// The norm (`normType`). Default L2.
    pub norm: Norm,
    /// OpenCV's `crossCheck`: [`BfMatcher::match_`] keeps only cross-checked pairs; `knn_match` then needs k = 1.
    pub cross_check: bool,
}

impl BfMatcher {
    /// A matcher with the given norm and cross-check flag.
    pub fn new(norm: Norm, cross_check: bool) -> Self {
        BfMatcher { norm, cross_check }
    }

    fn check<T: Descriptor>(&self, q: &ImageView<'_, T>, t: &ImageView<'_, T>, k: usize) -> Result<()> {
        q.require_non_empty("bf_matcher (query descriptors)")?;
        t.require_non_empty("bf_matcher (train descriptors)")?;
        if q.width() != t.width() {
            return Err(Error::invalid(
                WHAT,
                "train width",
                format!("{} (query width {})", t.width(), q.width()),
                "query and train descriptors must have the same length",
            ));
        }
        if k == 0 {
            return Err(Error::invalid(WHAT, "k", k, "k must be at least 1"));
        }
        if self.cross_check && k != 1 {
            return Err(Error::invalid(WHAT, "k", k, "cross-check needs k = 1 (as OpenCV)"));
        }
        Ok(())
    }

    /// For each query row, its `k` nearest train rows in ascending distance (fewer when the train set has fewer
    /// rows), as `cv2.BFMatcher.knnMatch(query, train, k)`. With cross-check (k must be 1) a query's list holds
    /// its cross-checked match or is empty.
    ///
    /// Errors: empty descriptor sets, different widths, k = 0, cross-check with k > 1, non-finite f32 values, the
    /// Hamming norm on f32.
    pub fn knn_match<T: Descriptor>(
        &self,
        query: ImageView<'_, T>,
        train: ImageView<'_, T>,
        k: usize,
    ) -> Result<Vec<Vec<DMatch>>> {
        self.check(&query, &train, k)?;
        if self.cross_check {
            let mut out: Vec<Vec<DMatch>> = vec![Vec::new(); query.height()];
            for m in self.cross_checked(query, train)? {
                out[m.query].push(m);
            }
            return Ok(out);
        }
        T::knn(query, train, k, self.norm)
    }

    /// The nearest train row of every query row (`cv2.BFMatcher.match`); with cross-check, only the queries that
    /// pass OpenCV's cross-check (see the module doc), in query order.
    pub fn match_<T: Descriptor>(&self, query: ImageView<'_, T>, train: ImageView<'_, T>) -> Result<Vec<DMatch>> {
        self.check(&query, &train, 1)?;
        if self.cross_check {
            return self.cross_checked(query, train);
        }
        Ok(T::knn(query, train, 1, self.norm)?.into_iter().flatten().collect())
    }

    fn cross_checked<T: Descriptor>(&self, q: ImageView<'_, T>, t: ImageView<'_, T>) -> Result<Vec<DMatch>> {
        let fwd = T::knn(q, t, 1, self.norm)?;
        let back = T::knn(t, q, 1, self.norm)?;
        Ok(fwd.into_iter().flatten().filter(|m| back[m.train].first().is_some_and(|b| b.train == m.query)).collect())
    }
}

/// Lowe's ratio test on k-nearest lists (k ≥ 2): keeps `list[0]` when `list[0].distance < ratio · list[1].distance`
/// (the comparison `m.distance < ratio * n.distance` of OpenCV's samples, in f64). Lists with fewer than two
/// matches are dropped.
///
/// Errors: a ratio that is not finite or not in (0, 1].
pub fn ratio_test(knn: &[Vec<DMatch>], ratio: f64) -> Result<Vec<DMatch>> {
    if !(ratio.is_finite() && ratio > 0.0 && ratio <= 1.0) {
        return Err(Error::invalid("ratio_test", "ratio", ratio, "the ratio must be in (0, 1]"));
    }
    Ok(knn
        .iter()
        .filter(|l| l.len() >= 2 && f64::from(l[0].distance) < ratio * f64::from(l[1].distance))
        .map(|l| l[0])
        .collect())
}
