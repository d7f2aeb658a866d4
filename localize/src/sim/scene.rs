//! Scenes for the ToF simulator: boxes, oriented boxes, vertical cylinders and planes, read from JSON.
//!
//! ```text
//! world frame: X east, Y north, Z up, metres; the floor is z = 0
//! hit(ray) = min over objects of the first t > 0 where the ray enters the object (slab test for boxes,
//!            quadratic + caps for cylinders, one division for planes)
//! ```
//! JSON: `{"name": "...", "room": {"min": [0, 0], "max": [8, 6]}, "objects": [{"type": "box", "min": [..3], "max":
//! [..3]}, {"type": "oriented_box", "center": [..3], "half_size": [..3], "yaw_deg": 30}, {"type": "cylinder",
//! "center": [x, y], "z_min": 0, "z_max": 1, "radius": 0.2}, {"type": "plane", "point": [..3], "normal": [..3]}]}`;
//! every object takes an optional `"albedo"` (0..1, default 0.6) used for the amplitude image.
//! [`Scene::laboratory`] is the default 8 × 6 m laboratory.

use crate::error::{Error, Result};
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

fn default_albedo() -> f64 {
    0.6
}

/// One primitive of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Object {
    /// Axis-aligned box between two corners.
    Box {
        /// Minimum corner.
        min: [f64; 3],
        /// Maximum corner.
        max: [f64; 3],
        /// Reflectivity in 0..1.
        #[serde(default = "default_albedo")]
        albedo: f64,
    },
    /// Box turned about the vertical by `yaw_deg` around its centre.
    OrientedBox {
        /// Centre.
        center: [f64; 3],
        /// Half extents along its own axes.
        half_size: [f64; 3],
        /// Rotation about +Z, degrees, counter-clockwise.
        yaw_deg: f64,
        /// Reflectivity in 0..1.
        #[serde(default = "default_albedo")]
        albedo: f64,
    },
    /// Vertical cylinder with flat caps.
    Cylinder {
        /// Axis position `[x, y]`.
        center: [f64; 2],
        /// Bottom height.
        z_min: f64,
        /// Top height.
        z_max: f64,
        /// Radius.
        radius: f64,
        /// Reflectivity in 0..1.
        #[serde(default = "default_albedo")]
        albedo: f64,
    },
    /// Infinite plane through `point` with `normal`.
    Plane {
        /// A point on the plane.
        point: [f64; 3],
        /// Normal (need not be unit).
        normal: [f64; 3],
        /// Reflectivity in 0..1.
        #[serde(default = "default_albedo")]
        albedo: f64,
    },
}

/// Horizontal outline of the room (for plots), `min`/`max` corners in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// South-west corner `[x, y]`.
    pub min: [f64; 2],
    /// North-east corner `[x, y]`.
    pub max: [f64; 2],
}

/// A scene: named objects and an optional room outline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Free-form name.
    #[serde(default)]
    pub name: String,
    /// Room outline; when absent [`Scene::outline`] uses the objects' bounding box.
    #[serde(default)]
    pub room: Option<Room>,
    /// The objects.
    pub objects: Vec<Object>,
}

/// A ray hit: distance along the (unnormalised) direction, surface normal, albedo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit is `origin + t · dir`.
    pub t: f64,
    /// Unit surface normal facing the ray origin.
    pub normal: DVec3,
    /// Reflectivity.
    pub albedo: f64,
}

fn slab(o: DVec3, inv: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, DVec3)> {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    let tmin = t0.min(t1);
    let tmax = t0.max(t1);
    let enter = tmin.max_element();
    let exit = tmax.min_element();
    if exit < enter.max(1e-9) || enter <= 1e-9 {
        return None;
    }
    let n = if enter == tmin.x {
        DVec3::new(-inv.x.signum(), 0.0, 0.0)
    } else if enter == tmin.y {
        DVec3::new(0.0, -inv.y.signum(), 0.0)
    } else {
        DVec3::new(0.0, 0.0, -inv.z.signum())
    };
    Some((enter, n))
}

impl Object {
    fn albedo(&self) -> f64 {
        match *self {
            Object::Box { albedo, .. }
            | Object::OrientedBox { albedo, .. }
            | Object::Cylinder { albedo, .. }
            | Object::Plane { albedo, .. } => albedo,
        }
    }

    /// First entry of the ray `o + t·d` (t > 0) into this object.
    pub fn intersect(&self, o: DVec3, d: DVec3) -> Option<Hit> {
        let albedo = self.albedo();
        let (t, normal) = match *self {
            Object::Box { min, max, .. } => slab(o, d.recip(), DVec3::from(min), DVec3::from(max))?,
            Object::OrientedBox { center, half_size, yaw_deg, .. } => {
                let (s, c) = yaw_deg.to_radians().sin_cos();
                let rel = o - DVec3::from(center);
                // Into the box frame: rotate by -yaw.
                let ol = DVec3::new(c * rel.x + s * rel.y, -s * rel.x + c * rel.y, rel.z);
                let dl = DVec3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z);
                let h = DVec3::from(half_size);
                let (t, nl) = slab(ol, dl.recip(), -h, h)?;
                (t, DVec3::new(c * nl.x - s * nl.y, s * nl.x + c * nl.y, nl.z))
            }
            Object::Cylinder { center, z_min, z_max, radius, .. } => {
                let c = DVec2::from(center);
                let oc = DVec2::new(o.x, o.y) - c;
                let dd = DVec2::new(d.x, d.y);
                let mut best: Option<(f64, DVec3)> = None;
                let a = dd.length_squared();
                if a > 1e-18 {
                    let b = oc.dot(dd);
                    let cc = oc.length_squared() - radius * radius;
                    let disc = b * b - a * cc;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = o.z + t * d.z;
                        if t > 1e-9 && z >= z_min && z <= z_max {
                            let p = oc + dd * t;
                            best = Some((t, DVec3::new(p.x, p.y, 0.0) / radius));
                        }
                    }
                }
                if d.z.abs() > 1e-18 {
                    for (zc, nz) in [(z_min, -1.0), (z_max, 1.0)] {
                        let t = (zc - o.z) / d.z;
                        if t > 1e-9
                            && (oc + dd * t).length_squared() <= radius * radius
                            && best.is_none_or(|(bt, _)| t < bt)
                        {
                            best = Some((t, DVec3::new(0.0, 0.0, nz)));
                        }
                    }
                }
                best?
            }
            Object::Plane { point, normal, .. } => {
                let n = DVec3::from(normal).normalize();
                let den = n.dot(d);
                if den.abs() < 1e-12 {
                    return None;
                }
                let t = n.dot(DVec3::from(point) - o) / den;
                if t <= 1e-9 {
                    return None;
                }
                (t, n)
            }
        };
        let normal = if normal.dot(d) > 0.0 { -normal } else { normal };
        Some(Hit { t, normal, albedo })
    }

    fn validate(&self, i: usize) -> std::result::Result<(), String> {
        let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let ok = match self {
            Object::Box { min, max, albedo } => {
                fin(min) && fin(max) && (0..3).all(|k| max[k] > min[k]) && (0.0..=1.0).contains(albedo)
            }
            Object::OrientedBox { center, half_size, yaw_deg, albedo } => {
                fin(center)
                    && half_size.iter().all(|&h| h.is_finite() && h > 0.0)
                    && yaw_deg.is_finite()
                    && (0.0..=1.0).contains(albedo)
            }
            Object::Cylinder { center, z_min, z_max, radius, albedo } => {
                fin(center) && fin(&[*z_min, *z_max]) && z_max > z_min && *radius > 0.0 && (0.0..=1.0).contains(albedo)
            }
            Object::Plane { point, normal, albedo } => {
                fin(point) && fin(normal) && DVec3::from(*normal).length() > 1e-12 && (0.0..=1.0).contains(albedo)
            }
        };
        if ok { Ok(()) } else { Err(format!("object {i} ({self:?}) has empty, inverted or non-finite geometry")) }
    }
}

impl Scene {
    /// Parses a scene from JSON text; `path` only names it in errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Scene> {
        let scene: Scene = serde_json::from_str(text)
            .map_err(|e| Error::Scene { path: path.to_path_buf(), reason: format!("does not parse: {e}") })?;
        scene.validate(path)?;
        Ok(scene)
    }

    /// Reads and validates a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        Scene::from_json(&text, path)
    }

    /// Checks that the scene describes something and that every object is well formed.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if self.objects.is_empty() {
            return Err(Error::Scene { path: path.to_path_buf(), reason: "describes nothing (0 objects)".into() });
        }
        for (i, o) in self.objects.iter().enumerate() {
            o.validate(i).map_err(|reason| Error::Scene { path: path.to_path_buf(), reason })?;
        }
        Ok(())
    }

    /// The scene as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Nearest hit of the ray `o + t·d`, t > 0.
    pub fn cast(&self, o: DVec3, d: DVec3) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for obj in &self.objects {
            if let Some(h) = obj.intersect(o, d)
                && best.is_none_or(|b| h.t < b.t)
            {
                best = Some(h);
            }
        }
        best
    }

    /// Room outline: [`Scene::room`], else the bounding box of the bounded objects.
    pub fn outline(&self) -> Room {
        if let Some(r) = self.room {
            return r;
        }
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for o in &self.objects {
            let (a, b) = match *o {
                Object::Box { min, max, .. } => (DVec2::new(min[0], min[1]), DVec2::new(max[0], max[1])),
                Object::OrientedBox { center, half_size, .. } => {
                    let r = DVec2::new(half_size[0], half_size[1]).length();
                    (DVec2::new(center[0], center[1]) - r, DVec2::new(center[0], center[1]) + r)
                }
                Object::Cylinder { center, radius, .. } => (DVec2::from(center) - radius, DVec2::from(center) + radius),
                Object::Plane { .. } => continue,
            };
            lo = lo.min(a);
            hi = hi.max(b);
        }
        if !lo.is_finite() {
            (lo, hi) = (DVec2::ZERO, DVec2::ZERO);
        }
        Room { min: lo.to_array(), max: hi.to_array() }
    }
}
