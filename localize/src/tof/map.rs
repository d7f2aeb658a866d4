//! Step 6: the map: landmarks (corners in world coordinates) and the relations stored between them.
//!
//! ```text
//! add_frame(corners, true pose):
//!     world(c) = pose ⊕ robot(c)  (XY rotated and shifted, Z = height)
//!     landmark(c) = an existing landmark within merge_radius (running mean of its position), else a new one
//!     for each variant, each relation (a, b) of the frame, canonical order:
//!         skip if a and b are the same landmark, or if the map already holds the relation (variant, level,
//!         landmark a, landmark b) with a descriptor within half the tolerances (a duplicate view)
//!         else store (variant, level, landmark a, landmark b, descriptor)
//! ```
//! A map built with known poses holds both variants' relations, so one map file serves `--variant faithful` and
//! `--variant invariant`. Slopes change as the robot turns, so the faithful relations of one pair are stored once
//! per distinct viewpoint; the invariant ones are nearly always duplicates after the first view.

use super::corners::ObservedCorner;
use super::params::{TofParams, Variant};
use super::relations::{Descriptor, relations, tolerances};
use crate::sim::Pose2;
use glam::{DVec2, DVec3};
use std::collections::HashMap;

/// A corner of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// World position, metres (Z = height above the floor).
    pub pos: DVec3,
    /// Observations merged into it.
    pub count: u32,
}

/// A stored relation between two landmarks, endpoints in canonical order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoredRelation {
    /// Descriptor kind.
    pub variant: Variant,
    /// Priority (level 1 or 2).
    pub level: u8,
    /// First landmark.
    pub a: u32,
    /// Second landmark.
    pub b: u32,
    /// Descriptor as observed when stored.
    pub desc: Descriptor,
}

/// Landmarks and relations. Build it with [`TofMap::add_frame`]; save and load it with [`super::mapfile`].
#[derive(Debug, Clone, Default)]
pub struct TofMap {
    /// Landmarks, indexed by the relations.
    pub landmarks: Vec<Landmark>,
    /// Stored relations.
    pub relations: Vec<StoredRelation>,
    /// Landmark position merge radius, metres (0.04).
    pub merge_radius: f64,
    grid: HashMap<(i32, i32, i32), Vec<u32>>,
    pairs: HashMap<(u8, u8, u32, u32), Vec<u32>>,
}

fn variant_code(v: Variant) -> u8 {
    match v {
        Variant::Faithful => 0,
        Variant::Invariant => 1,
    }
}

impl TofMap {
    /// An empty map.
    #[must_use]
    pub fn new() -> Self {
        TofMap { merge_radius: 0.04, ..Default::default() }
    }

    /// A map from loaded parts (rebuilds the look-up tables).
    #[must_use]
    pub fn from_parts(landmarks: Vec<Landmark>, relations: Vec<StoredRelation>) -> Self {
        let mut m = TofMap::new();
        for (i, l) in landmarks.iter().enumerate() {
            let c = m.cell(l.pos);
            m.grid.entry(c).or_default().push(i as u32);
        }
        for (i, r) in relations.iter().enumerate() {
            m.pairs.entry((variant_code(r.variant), r.level, r.a, r.b)).or_default().push(i as u32);
        }
        m.landmarks = landmarks;
        m.relations = relations;
        m
    }

    /// A map for localization only: no look-up tables for [`TofMap::add_frame`] (which then merges nothing and
    /// may store duplicates), so very large maps cost only their relations.
    #[must_use]
    pub fn for_lookup(landmarks: Vec<Landmark>, relations: Vec<StoredRelation>) -> Self {
        TofMap { landmarks, relations, ..TofMap::new() }
    }

    /// Relations of one variant.
    pub fn count(&self, v: Variant) -> usize {
        self.relations.iter().filter(|r| r.variant == v).count()
    }

    fn cell(&self, p: DVec3) -> (i32, i32, i32) {
        let s = self.merge_radius.max(1e-3);
        ((p.x / s).floor() as i32, (p.y / s).floor() as i32, (p.z / s).floor() as i32)
    }

    /// The landmark for a world point: the nearest within `merge_radius` (its mean updated), else a new one.
    pub fn landmark_for(&mut self, p: DVec3) -> u32 {
        let (cx, cy, cz) = self.cell(p);
        let mut best: Option<(f64, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &id in self.grid.get(&(cx + dx, cy + dy, cz + dz)).into_iter().flatten() {
                        let d = (self.landmarks[id as usize].pos - p).length();
                        if d < self.merge_radius && best.is_none_or(|(bd, _)| d < bd) {
                            best = Some((d, id));
                        }
                    }
                }
            }
        }
        if let Some((_, id)) = best {
            let l = &mut self.landmarks[id as usize];
            l.count += 1;
            l.pos += (p - l.pos) / f64::from(l.count);
            return id;
        }
        let id = self.landmarks.len() as u32;
        self.landmarks.push(Landmark { pos: p, count: 1 });
        let c = self.cell(p);
        self.grid.entry(c).or_default().push(id);
        id
    }

    /// Adds the corners of a frame seen from the known robot pose `pose`, and their relations of both variants
    /// (module doc). Returns the relations added (`StoredRelation` indices).
    pub fn add_frame(&mut self, corners: &[ObservedCorner], pose: Pose2, p: &TofParams) -> Vec<u32> {
        let ids: Vec<u32> = corners
            .iter()
            .map(|c| {
                let w = pose.apply(DVec2::new(c.robot.x, c.robot.y));
                self.landmark_for(DVec3::new(w.x, w.y, c.robot.z))
            })
            .collect();
        let mut added = Vec::new();
        for variant in [Variant::Faithful, Variant::Invariant] {
            let tol = tolerances(&TofParams { variant, ..*p });
            let (rels, _) = relations(corners, variant, p);
            for r in rels {
                let (a, b) = (ids[r.a], ids[r.b]);
                if a == b {
                    continue;
                }
                let key = (variant_code(variant), r.level, a, b);
                let dup = self.pairs.get(&key).is_some_and(|v| {
                    v.iter()
                        .any(|&i| (0..3).all(|k| (self.relations[i as usize].desc[k] - r.desc[k]).abs() < tol[k] / 2.0))
                });
                if dup {
                    continue;
                }
                let id = self.relations.len() as u32;
                self.relations.push(StoredRelation { variant, level: r.level, a, b, desc: r.desc });
                self.pairs.entry(key).or_default().push(id);
                added.push(id);
            }
        }
        added
    }
}
