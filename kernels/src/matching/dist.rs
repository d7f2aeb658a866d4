//! Distance kernels and the k-best selection of the brute-force matcher.
//!
//! ```text
//! pack query and train rows into contiguous buffers, width padded with zeros to a multiple of LANES,
//! row counts padded to multiples of the tile (padding rows are never selected)
//! for each band of BAND queries (rayon):                       bands are independent: thread-count invariant
//!     for each chunk of CHUNK trains (kept in L2):               trains visited in increasing index per query
//!         for each QB×TB tile: acc[q][t] += (q − t)²  (or |q − t|) over the LANES-wide columns
//!         for each pair: offer (distance, train index) to the query's k-best list (OpenCV's insertion rule)
//! ```
//!
//! The tile is 4 queries × 4 trains of `f32x16` accumulators on AVX-512 builds, 2 × 4 of `f32x8` on AVX2 and 2 × 4
//! of `f32x4` elsewhere (`wide` fixes the instruction set at compile time), so the accumulators, the four train
//! vectors and one query vector fit in the register file. AVX2 + FMA builds without AVX-512 run the same 2 × 4
//! `f32x8` arithmetic written with intrinsics (`avx2.rs`: bit-identical, about 1.4× faster on Zen 1), and sum
//! integer-valued descriptors whose sums are exact in f32 (SIFT's) exactly in i16/i32 (`knn_exact_int`: the same
//! integers, so the same distances, another 1.5×). The scalar oracle ([`knn_scalar_f32`]) sums columns in
//! order, one pair at a time; the SIMD path sums each lane's columns and then the lanes, so for general floats the
//! two differ by rounding (relative ~1e-6); for SIFT descriptors (integers, squared sums < 2²⁴) both are exact.

use super::{DMatch, Norm};
use rayon::prelude::*;

/// The k best (distance, train index) pairs of one query, in OpenCV's order.
///
/// Insertion follows `cv::batchDistance`: a candidate enters only if its distance is strictly below the current
/// k-th (initially `f32::MAX`), and it goes after every kept entry with an equal distance, so ties keep the lower
/// train index first (the train rows are offered in increasing order).
#[derive(Clone, Debug)]
pub(crate) struct KBest {
    pub dist: Vec<f32>,
    pub idx: Vec<usize>,
    /// The raw (squared for L2) value that produced `dist[k − 1]`, or +∞: a raw value at or above it cannot enter.
    raw_worst: f32,
}

impl KBest {
    pub fn new(k: usize) -> Self {
        KBest { dist: vec![f32::MAX; k], idx: vec![usize::MAX; k], raw_worst: f32::INFINITY }
    }

    /// Offers a candidate; `raw` is the accumulated value, turned into the distance by a square root when `SQRT`
    /// (L2) and used as is otherwise (L1, Hamming).
    #[inline]
    pub fn offer<const SQRT: bool>(&mut self, raw: f32, j: usize) {
        // The square root is monotone non-decreasing, so raw ≥ raw_worst implies d ≥ dist[k − 1]: no entry.
        if raw >= self.raw_worst {
            return;
        }
        let d = if SQRT { raw.sqrt() } else { raw };
        let k = self.dist.len();
        if d.is_nan() || d >= self.dist[k - 1] {
            return;
        }
        let mut p = k - 1;
        while p > 0 && self.dist[p - 1] > d {
            self.dist[p] = self.dist[p - 1];
            self.idx[p] = self.idx[p - 1];
            p -= 1;
        }
        self.dist[p] = d;
        self.idx[p] = j;
        if self.idx[k - 1] != usize::MAX {
            self.raw_worst = if SQRT { sqrt_bound(self.dist[k - 1]) } else { self.dist[k - 1] };
        }
    }

    pub fn into_matches(self, query: usize) -> Vec<DMatch> {
        self.dist
            .into_iter()
            .zip(self.idx)
            .filter(|&(_, j)| j != usize::MAX)
            .map(|(distance, train)| DMatch { query, train, distance })
            .collect()
    }
}

/// The smallest `r ≥ 0` with `sqrt(r) ≥ d` (f32): every raw value at or above it gives a distance ≥ `d`.
fn sqrt_bound(d: f32) -> f32 {
    let mut r = d * d;
    while r.sqrt() < d && r < f32::MAX {
        r = f32::from_bits(r.to_bits() + 1);
    }
    while r > 0.0 && f32::from_bits(r.to_bits() - 1).sqrt() >= d {
        r = f32::from_bits(r.to_bits() - 1);
    }
    r
}

/// The scalar oracle: straight loops over the rows in order.
pub(crate) fn knn_scalar_f32(q: &[f32], t: &[f32], width: usize, k: usize, norm: Norm) -> Vec<KBest> {
    let nq = q.len() / width.max(1);
    let nt = t.len() / width.max(1);
    (0..nq)
        .map(|i| {
            let a = &q[i * width..(i + 1) * width];
            let mut best = KBest::new(k);
            for j in 0..nt {
                let b = &t[j * width..(j + 1) * width];
                let raw = match norm {
                    Norm::L1 => a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>(),
                    _ => a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>(),
                };
                if norm == Norm::L2 {
                    best.offer::<true>(raw, j);
                } else {
                    best.offer::<false>(raw, j);
                }
            }
            best
        })
        .collect()
}

/// Hamming k-best over packed u64 rows of `words` words each.
pub(crate) fn knn_hamming(q: &[u64], t: &[u64], words: usize, nq: usize, nt: usize, k: usize) -> Vec<KBest> {
    const BAND: usize = 16;
    let mut out: Vec<KBest> = (0..nq).map(|_| KBest::new(k)).collect();
    out.par_chunks_mut(BAND).enumerate().for_each(|(bi, band)| {
        for (o, best) in band.iter_mut().enumerate() {
            let i = bi * BAND + o;
            let a = &q[i * words..(i + 1) * words];
            for j in 0..nt {
                let b = &t[j * words..(j + 1) * words];
                let d: u32 = a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum();
                best.offer::<false>(d as f32, j);
            }
        }
    });
    out
}

/// The generic tile loop over one `wide` vector type: `LANES`, the tile shape and `knn_simd_f32`.
#[cfg(any(
    test,
    not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))
))]
macro_rules! simd_impl {
    ($v:ty, $lanes:expr, $qb:expr, $tb:expr) => {
        /// Lanes of the SIMD vector this build uses.
        pub(crate) const LANES: usize = $lanes;
        pub(crate) const QB: usize = $qb;
        pub(crate) const TB: usize = $tb;
        type V = $v;

        #[inline(always)]
        fn load(s: &[f32]) -> V {
            let a: [f32; LANES] = s[..LANES].try_into().expect("LANES elements");
            V::from(a)
        }

        /// One QB×TB tile: raw distances of queries `q[0..QB]` to trains `t[0..TB]` (packed rows of `w` floats,
        /// `w` a multiple of LANES).
        #[inline(always)]
        fn tile(q: &[f32], t: &[f32], w: usize, l1: bool, out: &mut [[f32; TB]; QB]) {
            let mut acc = [[V::ZERO; TB]; QB];
            let mut c = 0;
            while c < w {
                let tv: [V; TB] = std::array::from_fn(|j| load(&t[j * w + c..]));
                for i in 0..QB {
                    let qv = load(&q[i * w + c..]);
                    for j in 0..TB {
                        let d = qv - tv[j];
                        acc[i][j] = if l1 { acc[i][j] + d.abs() } else { d.mul_add(d, acc[i][j]) };
                    }
                }
                c += LANES;
            }
            for i in 0..QB {
                for j in 0..TB {
                    out[i][j] = acc[i][j].reduce_add();
                }
            }
        }

        /// SIMD k-best. `q` holds `nq_pad` rows and `t` holds `nt_pad` rows of `w` floats (`w` a multiple of
        /// [`LANES`], row counts multiples of `ROW_MULTIPLE`); only the first `nq` / `nt` rows are real.
        pub(crate) fn knn_simd_f32(
            q: &[f32],
            t: &[f32],
            w: usize,
            nq: usize,
            nt: usize,
            k: usize,
            norm: Norm,
        ) -> Vec<KBest> {
            const BAND: usize = 32; // queries per rayon task (a multiple of QB)
            const CHUNK: usize = 256; // trains per cache block (a multiple of TB)
            let l1 = norm == Norm::L1;
            let nt_pad = t.len() / w;
            let mut out: Vec<KBest> = (0..nq).map(|_| KBest::new(k)).collect();
            out.par_chunks_mut(BAND).enumerate().for_each(|(bi, band)| {
                let q0 = bi * BAND;
                let mut d = [[0f32; TB]; QB];
                let mut c0 = 0;
                while c0 < nt {
                    let c1 = (c0 + CHUNK).min(nt_pad);
                    let mut qi = 0;
                    while qi < band.len() {
                        let qrows = &q[(q0 + qi) * w..(q0 + qi + QB) * w];
                        let mut tj = c0;
                        while tj < c1 {
                            tile(qrows, &t[tj * w..(tj + TB) * w], w, l1, &mut d);
                            for a in 0..QB.min(band.len() - qi) {
                                let best = &mut band[qi + a];
                                for b in 0..TB {
                                    let j = tj + b;
                                    if j < nt {
                                        if l1 {
                                            best.offer::<false>(d[a][b], j);
                                        } else {
                                            best.offer::<true>(d[a][b], j);
                                        }
                                    }
                                }
                            }
                            tj += TB;
                        }
                        qi += QB;
                    }
                    c0 = c1;
                }
            });
            out
        }
    };
}

/// The tile loop over `wide` vectors: the SIMD path of builds without AVX2 + FMA (or with AVX-512), and in AVX2
/// test builds the `f32x8` oracle that `avx2.rs` must equal bit for bit.
#[cfg(any(
    test,
    not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))
))]
pub(crate) mod wide_tile {
    use super::{KBest, Norm};
    use rayon::prelude::*;

    #[cfg(target_feature = "avx512f")]
    simd_impl!(wide::f32x16, 16, 4, 4);
    #[cfg(all(not(target_feature = "avx512f"), target_feature = "avx2"))]
    simd_impl!(wide::f32x8, 8, 2, 4);
    #[cfg(not(any(target_feature = "avx512f", target_feature = "avx2")))]
    simd_impl!(wide::f32x4, 4, 2, 4);
}

// AVX2 + FMA without AVX-512: the intrinsics tile loop (same arithmetic as the `f32x8` tile with FMA).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")))]
mod avx2;
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma",
    not(target_feature = "avx512f")
))]
use avx2 as simd_path;
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma",
    not(target_feature = "avx512f")
)))]
use wide_tile as simd_path;

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma",
    not(target_feature = "avx512f")
))]
pub(crate) use avx2::knn_exact_int;
pub(crate) use simd_path::{LANES, knn_simd_f32};

/// The exact integer path of AVX2 builds (`avx2.rs`); other builds always use the `f32` path.
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma",
    not(target_feature = "avx512f")
)))]
pub(crate) fn knn_exact_int(
    _q: crate::image::ImageView<'_, f32>,
    _t: crate::image::ImageView<'_, f32>,
    _k: usize,
    _norm: Norm,
) -> Option<Vec<KBest>> {
    None
}
use simd_path::{QB, TB};

/// Row-count multiple the SIMD path needs for queries and trains (padding rows are ignored).
pub(crate) const ROW_MULTIPLE: usize = if QB > TB { QB } else { TB };
