//! Step 3–4: spatial relations between corners of one level, the identification test, and the grid index.
//!
//! ```text
//! faithful:  d = p_a − p_b (camera frame),  N = |d|,  Sy = dx/dy,  Sz = dx/dz
//!            |dy| < min_denominator or |dz| < min_denominator  →  no faithful relation for this pair
//! invariant: h = height above the floor (robot frame Z),  N = |d|,  Δh = |h_a − h_b|,  h̄ = (h_a + h_b)/2
//! R1 ~ R2  ⇔  |N1 − N2| < τ_si  and  |S1 − S2| < τ_sl for both slopes   (invariant: |Δh1 − Δh2|, |h̄1 − h̄2| < τ_h)
//! index: cell = (level, ⌊N/τ_N⌋, ⌊c2/τ_2⌋, ⌊c3/τ_3⌋) in a hash map; a query visits the 27 cells around its own
//! ```
//! **Near-zero denominators.** Sy and Sz are both symmetric in the pair (swap the endpoints and numerator and
//! denominator change sign together), but a slope whose denominator is within the corner noise (≈1 cm at σ = 1 cm)
//! has an arbitrary size and sign, so it can neither be stored nor matched with τ_sl = 0.005. Such pairs are dropped
//! by the faithful variant (`min_denominator`, 1 cm) and counted; the invariant variant has no denominator.
//! Slopes are then bounded by |dx|/min_denominator ≤ 500 for pairs within 5 m, so cell numbers fit an `i32`.
//!
//! **Endpoint order** (which observed corner goes with which stored corner): every relation is stored with its
//! endpoints in a canonical order, so the correspondence is "first with first". Faithful: left to right in the
//! camera (smaller x first); slopes only match from similar viewpoints, where left stays left. Invariant: higher
//! corner first (height does not change when the robot moves); pairs with |h_a − h_b| < order_eps fall back to
//! left-to-right, which is right when the pair is seen from the same side as in the map and wrong (a 180° flip that
//! the Chebyshev filter must remove) when seen from behind.
//!
//! The grid has one cell per tolerance, so every stored relation within tolerance of a query lies in the 27 cells
//! around the query's cell: a query costs 27 hash look-ups plus the candidates, whatever the map size.

use super::corners::ObservedCorner;
use super::params::{TofParams, Variant};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A relation descriptor: `(N, Sy, Sz)` (faithful) or `(N, Δh, h̄)` (invariant).
pub type Descriptor = [f64; 3];

/// `(N, Sy, Sz)` of a pair of camera points, or `None` when a slope denominator is below `min_den`.
#[must_use]
pub fn faithful_descriptor(a: glam::DVec3, b: glam::DVec3, min_den: f64) -> Option<Descriptor> {
    let d = a - b;
    if d.y.abs() < min_den || d.z.abs() < min_den || !d.is_finite() {
        return None;
    }
    Some([d.length(), d.x / d.y, d.x / d.z])
}

/// `(N, Δh, h̄)` of a pair of robot-frame (or world) points; Z is the height.
#[must_use]
pub fn invariant_descriptor(a: glam::DVec3, b: glam::DVec3) -> Descriptor {
    [(a - b).length(), (a.z - b.z).abs(), (a.z + b.z) / 2.0]
}

/// The identification test: every component within its tolerance (strict `<`, as the paper).
///
/// ```
/// use peregrine_localize::tof::relations::identifies;
/// // Table 1, first row of the paper, as (N, Sy, Sz).
/// assert!(identifies(&[0.638492, 0.148803, 0.045169], &[0.639393, 0.148148, 0.046868], &[0.005; 3]));
/// assert!(!identifies(&[0.63, 0.14, 0.04], &[0.64, 0.14, 0.04], &[0.005; 3]));
/// ```
#[must_use]
pub fn identifies(observed: &Descriptor, stored: &Descriptor, tol: &[f64; 3]) -> bool {
    (0..3).all(|k| (observed[k] - stored[k]).abs() < tol[k])
}

/// Tolerances of a variant: `[τ_si, τ_sl, τ_sl]` or `[τ_si, τ_h, τ_h]`.
#[must_use]
pub fn tolerances(p: &TofParams) -> [f64; 3] {
    match p.variant {
        Variant::Faithful => [p.tau_si, p.tau_sl, p.tau_sl],
        Variant::Invariant => [p.tau_si, p.tau_h, p.tau_h],
    }
}

/// True when the canonical order of the pair `(a, b)` is `(b, a)` (module doc, "Endpoint order").
#[must_use]
pub fn swapped(variant: Variant, a: &ObservedCorner, b: &ObservedCorner, order_eps: f64) -> bool {
    match variant {
        Variant::Invariant if (a.robot.z - b.robot.z).abs() >= order_eps => b.robot.z > a.robot.z,
        _ => b.cam.x < a.cam.x,
    }
}

/// A relation of an observed frame: endpoints `a`, `b` (indices into the frame's corners, canonical order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relation {
    /// Priority (the corners' level).
    pub level: u8,
    /// First endpoint.
    pub a: usize,
    /// Second endpoint.
    pub b: usize,
    /// Descriptor.
    pub desc: Descriptor,
}

/// Every relation of `variant` between corners of the same level, in canonical order; also returns how many pairs
/// the faithful variant dropped for a near-zero denominator.
#[must_use]
pub fn relations(corners: &[ObservedCorner], variant: Variant, p: &TofParams) -> (Vec<Relation>, usize) {
    let mut out = Vec::new();
    let mut degenerate = 0;
    for i in 0..corners.len() {
        for j in i + 1..corners.len() {
            let (ci, cj) = (&corners[i], &corners[j]);
            if ci.level != cj.level {
                continue;
            }
            let (a, b) = if swapped(variant, ci, cj, p.order_eps) { (j, i) } else { (i, j) };
            let desc = match variant {
                Variant::Faithful => match faithful_descriptor(corners[a].cam, corners[b].cam, p.min_denominator) {
                    Some(d) => d,
                    None => {
                        degenerate += 1;
                        continue;
                    }
                },
                Variant::Invariant => invariant_descriptor(corners[a].robot, corners[b].robot),
            };
            out.push(Relation { level: ci.level, a, b, desc });
        }
    }
    (out, degenerate)
}

/// FxHash-style multiplicative hasher for the small integer keys of the index.
#[derive(Default, Clone, Copy)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type Cell = (u8, i32, i32, i32);

/// Grid index of stored relations (module doc): one cell per tolerance in each descriptor component.
#[derive(Debug, Clone, Default)]
pub struct RelationIndex {
    tol: [f64; 3],
    cells: HashMap<Cell, Vec<u32>, BuildHasherDefault<CellHasher>>,
}

fn cell_of(level: u8, d: &Descriptor, tol: &[f64; 3]) -> Cell {
    let c = |k: usize| (d[k] / tol[k]).floor().clamp(-1e9, 1e9) as i32;
    (level, c(0), c(1), c(2))
}

impl RelationIndex {
    /// An empty index for tolerances `tol`.
    #[must_use]
    pub fn new(tol: [f64; 3]) -> Self {
        RelationIndex { tol, cells: HashMap::default() }
    }

    /// Adds relation `id`.
    pub fn insert(&mut self, id: u32, level: u8, d: &Descriptor) {
        self.cells.entry(cell_of(level, d, &self.tol)).or_default().push(id);
    }

    /// Calls `f(id)` for every stored relation in the 27 cells around `d` (a superset of the matches).
    pub fn candidates(&self, level: u8, d: &Descriptor, mut f: impl FnMut(u32)) {
        let (l, c0, c1, c2) = cell_of(level, d, &self.tol);
        for i in -1..=1 {
            for j in -1..=1 {
                for k in -1..=1 {
                    if let Some(v) = self.cells.get(&(l, c0 + i, c1 + j, c2 + k)) {
                        v.iter().for_each(|&id| f(id));
                    }
                }
            }
        }
    }

    /// Number of non-empty cells.
    #[must_use]
    pub fn cells(&self) -> usize {
        self.cells.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's Table 1 as (observed Sy, Sz, N, stored Sy, Sz, N).
    const TABLE1: [[f64; 6]; 10] = [
        [0.148803, 0.045169, 0.638492, 0.148148, 0.046868, 0.639393],
        [0.017528, 0.003643, 0.550909, 0.018519, 0.008466, 0.546147],
        [0.341993, 0.471470, 0.499058, 0.338043, 0.471988, 0.495946],
        [0.010794, 0.026259, 0.977325, 0.014683, 0.025786, 0.975971],
        [1.024206, 0.832313, 0.740300, 1.022245, 0.835643, 0.737851],
        [0.257143, 0.257885, 0.620442, 0.257143, 0.259601, 0.618227],
        [0.562114, 0.330744, 0.558678, 0.562114, 0.331833, 0.557799],
        [0.257143, 0.274846, 0.602269, 0.257143, 0.271577, 0.605315],
        [0.470173, 0.456345, 0.532023, 0.469658, 0.457272, 0.531060],
        [0.100000, 0.103997, 0.370625, 0.100000, 0.099922, 0.371421],
    ];

    #[test]
    fn paper_table_1_every_pair_identifies() {
        let p = TofParams::default();
        let tol = tolerances(&p);
        assert_eq!(tol, [0.005; 3]);
        let mut index = RelationIndex::new(tol);
        for (i, r) in TABLE1.iter().enumerate() {
            index.insert(i as u32, 1, &[r[5], r[3], r[4]]);
        }
        for (i, r) in TABLE1.iter().enumerate() {
            let obs = [r[2], r[0], r[1]];
            let stored = [r[5], r[3], r[4]];
            assert!(identifies(&obs, &stored, &tol), "row {i}: {obs:?} vs {stored:?}");
            // The index must return the stored relation among its candidates.
            let mut found = false;
            index.candidates(1, &obs, |id| found |= id == i as u32);
            assert!(found, "row {i} not in the index's candidates");
            // Level 2 never sees level-1 relations.
            index.candidates(2, &obs, |_| panic!("level 2 candidate"));
        }
        // And a test that can fail: shifting any component by 0.006 breaks the identification.
        for k in 0..3 {
            let r = TABLE1[0];
            let mut obs = [r[5], r[3], r[4]];
            obs[k] += 0.006;
            assert!(!identifies(&obs, &[r[5], r[3], r[4]], &tol));
        }
    }

    #[test]
    fn descriptors_are_symmetric_and_degenerate_pairs_refused() {
        use glam::DVec3;
        let (a, b) = (DVec3::new(0.3, 0.2, 2.0), DVec3::new(-0.4, -0.1, 2.5));
        let (d1, d2) = (faithful_descriptor(a, b, 0.01).unwrap(), faithful_descriptor(b, a, 0.01).unwrap());
        assert_eq!(d1, d2);
        assert!((d1[1] - 0.7 / 0.3).abs() < 1e-12 && (d1[2] - 0.7 / -0.5).abs() < 1e-12);
        assert!(faithful_descriptor(a, DVec3::new(0.0, 0.205, 1.0), 0.01).is_none());
        assert_eq!(invariant_descriptor(a, b), invariant_descriptor(b, a));
    }

    #[test]
    fn index_finds_every_match_near_cell_borders() {
        let tol = [0.005, 0.005, 0.005];
        let mut index = RelationIndex::new(tol);
        let mut rng = crate::sim::Rng::new(3);
        let stored: Vec<Descriptor> =
            (0..2000).map(|_| [rng.uniform() * 0.2, rng.uniform() * 0.2 - 0.1, rng.uniform() * 0.1]).collect();
        for (i, d) in stored.iter().enumerate() {
            index.insert(i as u32, 1, d);
        }
        for _ in 0..500 {
            let q = [rng.uniform() * 0.2, rng.uniform() * 0.2 - 0.1, rng.uniform() * 0.1];
            let brute: Vec<u32> =
                (0..stored.len() as u32).filter(|&i| identifies(&q, &stored[i as usize], &tol)).collect();
            let mut got = Vec::new();
            index.candidates(1, &q, |id| {
                if identifies(&q, &stored[id as usize], &tol) {
                    got.push(id)
                }
            });
            got.sort_unstable();
            assert_eq!(got, brute);
        }
    }
}
