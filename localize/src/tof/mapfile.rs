//! The map file format, version 1: a fixed header, then a checksummed payload. Written atomically.
//!
//! ```text
//! offset size  field
//!  0      8    magic "PGTOFMAP"
//!  8      4    version (u32 LE) = 1; a newer version is refused
//! 12      8    meta_len (u64 LE): bytes of UTF-8 JSON metadata (the TofParams used to build the map)
//! 20      8    n_landmarks (u64 LE)
//! 28      8    n_relations (u64 LE)
//! 36      8    checksum: FNV-1a 64 of the payload
//! 44      …    payload = meta | landmarks (x, y, z f64, count u32: 28 B each)
//!                             | relations (variant u8, level u8, a u32, b u32, desc 3 × f64: 34 B each)
//! file length must be exactly 44 + meta_len + 28 n_landmarks + 34 n_relations
//! ```
//! `save` writes `MAP.tmp-<pid>` beside the target, flushes it to disk, then renames it over the target, so a
//! crash leaves either the old map or the new one. `load` reads the whole file and checks length, magic, version,
//! checksum and every index before it builds the map: a refused file leaves nothing half-loaded.

use super::map::{Landmark, StoredRelation, TofMap};
use super::params::{TofParams, Variant};
use crate::error::{Error, MapFileError, Result};
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// Magic bytes.
pub const MAGIC: &[u8; 8] = b"PGTOFMAP";
/// Newest version this build writes and reads.
pub const VERSION: u32 = 1;
const HEADER: usize = 44;
const LANDMARK: usize = 28;
const RELATION: usize = 34;

/// FNV-1a, 64 bits.
#[must_use]
pub fn fnv1a64(data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The file's bytes for `map` built with `params`.
#[must_use]
pub fn encode(map: &TofMap, params: &TofParams) -> Vec<u8> {
    let meta = serde_json::to_vec(params).unwrap_or_default();
    let mut payload = Vec::with_capacity(meta.len() + LANDMARK * map.landmarks.len() + RELATION * map.relations.len());
    payload.extend_from_slice(&meta);
    for l in &map.landmarks {
        for v in l.pos.to_array() {
            payload.extend_from_slice(&v.to_le_bytes());
        }
        payload.extend_from_slice(&l.count.to_le_bytes());
    }
    for r in &map.relations {
        payload.push(match r.variant {
            Variant::Faithful => 0,
            Variant::Invariant => 1,
        });
        payload.push(r.level);
        payload.extend_from_slice(&r.a.to_le_bytes());
        payload.extend_from_slice(&r.b.to_le_bytes());
        for v in r.desc {
            payload.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&(map.landmarks.len() as u64).to_le_bytes());
    out.extend_from_slice(&(map.relations.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap_or_default())
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap_or_default())
}
fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_bits(u64_at(b, o))
}

/// Decodes file bytes into the map and the parameters it was built with, or says why not.
pub fn decode(bytes: &[u8]) -> std::result::Result<(TofMap, TofParams), MapFileError> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(if bytes.len() < 8 && MAGIC.starts_with(bytes) {
            MapFileError::Truncated { len: bytes.len() as u64, expected: HEADER as u64 }
        } else {
            MapFileError::BadMagic
        });
    }
    if bytes.len() < HEADER {
        return Err(MapFileError::Truncated { len: bytes.len() as u64, expected: HEADER as u64 });
    }
    let version = u32_at(bytes, 8);
    if version > VERSION {
        return Err(MapFileError::FutureVersion { found: version, supported: VERSION });
    }
    if version == 0 {
        return Err(MapFileError::Inconsistent("version 0 does not exist".into()));
    }
    let (meta_len, nl, nr) = (u64_at(bytes, 12), u64_at(bytes, 20), u64_at(bytes, 28));
    let expected = (nl.checked_mul(LANDMARK as u64))
        .and_then(|a| nr.checked_mul(RELATION as u64).and_then(|b| a.checked_add(b)))
        .and_then(|a| a.checked_add(meta_len))
        .and_then(|a| a.checked_add(HEADER as u64))
        .ok_or_else(|| MapFileError::Inconsistent("counts overflow".into()))?;
    let len = bytes.len() as u64;
    if len < expected {
        return Err(MapFileError::Truncated { len, expected });
    }
    if len > expected {
        return Err(MapFileError::Inconsistent(format!("{} trailing bytes after the relations", len - expected)));
    }
    let payload = &bytes[HEADER..];
    let (found, stored) = (fnv1a64(payload), u64_at(bytes, 36));
    if found != stored {
        return Err(MapFileError::Checksum { found, stored });
    }
    let meta_len = meta_len as usize;
    let params: TofParams = serde_json::from_slice(&payload[..meta_len])
        .map_err(|e| MapFileError::Inconsistent(format!("metadata does not parse: {e}")))?;
    let (nl, nr) = (nl as usize, nr as usize);
    let mut landmarks = Vec::with_capacity(nl);
    let mut o = meta_len;
    for i in 0..nl {
        let pos = DVec3::new(f64_at(payload, o), f64_at(payload, o + 8), f64_at(payload, o + 16));
        if !pos.is_finite() {
            return Err(MapFileError::Inconsistent(format!("landmark {i} is not finite")));
        }
        landmarks.push(Landmark { pos, count: u32_at(payload, o + 24) });
        o += LANDMARK;
    }
    let mut relations = Vec::with_capacity(nr);
    for i in 0..nr {
        let variant = match payload[o] {
            0 => Variant::Faithful,
            1 => Variant::Invariant,
            v => {
                return Err(MapFileError::Inconsistent(format!("relation {i}: variant code {v}")));
            }
        };
        let level = payload[o + 1];
        let (a, b) = (u32_at(payload, o + 2), u32_at(payload, o + 6));
        let desc = [f64_at(payload, o + 10), f64_at(payload, o + 18), f64_at(payload, o + 26)];
        if !(1..=2).contains(&level)
            || a as usize >= nl
            || b as usize >= nl
            || a == b
            || !desc.iter().all(|v| v.is_finite())
        {
            return Err(MapFileError::Inconsistent(format!(
                "relation {i}: level {level}, landmarks {a}, {b}, {desc:?}"
            )));
        }
        relations.push(StoredRelation { variant, level, a, b, desc });
        o += RELATION;
    }
    Ok((TofMap::from_parts(landmarks, relations), params))
}

/// Writes `map` atomically (temporary file, fsync, rename).
pub fn save(path: impl AsRef<Path>, map: &TofMap, params: &TofParams) -> Result<()> {
    let path = path.as_ref();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "map".into());
    let tmp = path.with_file_name(format!("{name}.tmp-{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&encode(map, params))?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Io { path: path.to_path_buf(), source: e }
    })
}

/// Reads a map file; refuses truncated, corrupted, future-version or inconsistent files (module doc).
pub fn load(path: impl AsRef<Path>) -> Result<(TofMap, TofParams)> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(Error::io(path))?;
    decode(&bytes).map_err(|reason| Error::MapFile { path: path.to_path_buf(), reason })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> TofMap {
        let lm = vec![
            Landmark { pos: DVec3::new(1.0, 2.0, 0.5), count: 3 },
            Landmark { pos: DVec3::new(2.0, 2.5, 0.75), count: 1 },
            Landmark { pos: DVec3::new(0.5, 4.0, 1.2), count: 2 },
        ];
        let rel = vec![
            StoredRelation { variant: Variant::Faithful, level: 1, a: 0, b: 1, desc: [1.2, 0.3, -0.4] },
            StoredRelation { variant: Variant::Invariant, level: 2, a: 2, b: 1, desc: [2.0, 0.45, 0.975] },
        ];
        TofMap::from_parts(lm, rel)
    }

    #[test]
    fn round_trip_is_exact() {
        let dir = std::env::temp_dir().join(format!("pg-tofmap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lab.map");
        let p = TofParams { tau_h: 0.02, ..TofParams::default() };
        save(&path, &sample(), &p).unwrap();
        let (m, q) = load(&path).unwrap();
        assert_eq!((m.landmarks.clone(), m.relations.clone()), (sample().landmarks, sample().relations));
        assert_eq!(q, p);
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn every_refusal() {
        let good = encode(&sample(), &TofParams::default());
        assert!(decode(&good).is_ok());
        // Truncated anywhere: header, payload, last byte.
        for cut in [4, 20, HEADER + 3, good.len() - 1] {
            assert!(matches!(decode(&good[..cut]), Err(MapFileError::Truncated { .. })), "cut {cut}");
        }
        // One flipped bit in the payload.
        let mut bad = good.clone();
        let last = bad.len() - 5;
        bad[last] ^= 0x10;
        assert!(matches!(decode(&bad), Err(MapFileError::Checksum { .. })));
        // A future version.
        let mut fut = good.clone();
        fut[8..12].copy_from_slice(&2u32.to_le_bytes());
        assert_eq!(decode(&fut).unwrap_err(), MapFileError::FutureVersion { found: 2, supported: 1 });
        // Not a map at all.
        assert_eq!(decode(b"GIF89a......").unwrap_err(), MapFileError::BadMagic);
        // Trailing garbage.
        let mut long = good.clone();
        long.push(0);
        assert!(matches!(decode(&long), Err(MapFileError::Inconsistent(_))));
        // A relation naming a missing landmark, with a checksum that matches (so only the index check catches it).
        let mut m = sample();
        m.relations[0].b = 7;
        assert!(matches!(decode(&encode(&m, &TofParams::default())), Err(MapFileError::Inconsistent(_))));
        // Through `load`: the error names the file.
        let dir = std::env::temp_dir().join(format!("pg-tofmap-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.map");
        std::fs::write(&path, &good[..good.len() / 2]).unwrap();
        let e = load(&path).unwrap_err();
        assert!(matches!(e, Error::MapFile { reason: MapFileError::Truncated { .. }, .. }));
        assert!(e.to_string().contains("bad.map"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
