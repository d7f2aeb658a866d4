//! Golden dispatch for the camera-geometry kernels (`kernels::geometry`): Rodrigues, projection, undistortion,
//! solve_pnp and solve_pnp_ransac. Inputs are f64 `.npy` point lists; outputs are flat f64 rows laid out as the
//! goldens of `fixtures/cases_pnp.py`:
//!
//! ```text
//! rodrigues            [R (9, row-major), J (3×9)]          rodrigues_inverse  [r (3), J (9×3)]
//! project_points       N×2 pixels                           project_points_jacobian  2N×(10+n)
//! undistort_points     N×2 normalised coordinates
//! solve_pnp            [rvec, tvec, rms, reprojected points (2N)]
//! solve_pnp_ransac     [rvec, tvec, inlier mask (N, 0/1)]
//! ```

use std::path::Path;

use glam::{DVec2, DVec3};
use peregrine::kernels::Depth;
use peregrine::kernels::geometry::{self, Camera, Distortion, PnpParams, RansacParams};
use peregrine::kernels::io;
use serde_json::Value;

use super::run::{Dense, Output, R, f64_of, kerr};

fn row(data: Vec<f64>) -> Output {
    Output::Dense(Dense { width: data.len(), height: 1, depth: Depth::F64, data })
}

fn table(data: Vec<f64>, width: usize) -> Output {
    Output::Dense(Dense { width, height: data.len() / width.max(1), depth: Depth::F64, data })
}

/// Input `i` of a case as a flat f64 list; its shape must end in `cols`.
pub fn array(fixtures: &Path, inputs: &[String], i: usize, cols: usize) -> R<Vec<f64>> {
    let rel = inputs.get(i).ok_or_else(|| format!("manifest: input {i} missing"))?;
    let a = io::read_npy_array(fixtures.join(rel)).map_err(|e| format!("input {rel}: {e}"))?;
    if a.shape.last() != Some(&cols) {
        return Err(format!("input {rel}: shape {:?} does not end in {cols}", a.shape));
    }
    Ok(a.data)
}

fn pts3(v: &[f64]) -> Vec<DVec3> {
    v.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect()
}
fn pts2(v: &[f64]) -> Vec<DVec2> {
    v.chunks_exact(2).map(|p| DVec2::new(p[0], p[1])).collect()
}

fn vec3(p: &Value, key: &str) -> R<[f64; 3]> {
    let v = p.get(key).and_then(Value::as_array).ok_or_else(|| format!("manifest: {key:?} is not a list"))?;
    match v.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>().as_deref() {
        Some([a, b, c]) => Ok([*a, *b, *c]),
        _ => Err(format!("manifest: {key:?} is not three numbers")),
    }
}

fn camera(p: &Value) -> R<Camera> {
    let c = p.get("camera").ok_or("manifest: missing camera")?;
    Ok(Camera { fx: f64_of(c, "fx")?, fy: f64_of(c, "fy")?, cx: f64_of(c, "cx")?, cy: f64_of(c, "cy")? })
}

fn dist(p: &Value) -> R<Distortion> {
    let v = p.get("dist").and_then(Value::as_array).ok_or("manifest: dist is not a list")?;
    let d: Vec<f64> = v
        .iter()
        .map(|x| x.as_f64().ok_or_else(|| "manifest: dist holds a non-number".to_string()))
        .collect::<R<_>>()?;
    Distortion::from_slice(&d).map_err(kerr)
}

/// Runs a geometry case, or `None` when `kernel` is not one of this family's.
pub fn run(fixtures: &Path, kernel: &str, p: &Value, inputs: &[String]) -> Option<R<Output>> {
    let out = match kernel {
        "rodrigues" => (|| {
            let r = array(fixtures, inputs, 0, 3)?;
            let o = geometry::rodrigues([r[0], r[1], r[2]]).map_err(kerr)?;
            Ok(row(o.matrix.iter().flatten().chain(o.jacobian.iter().flatten()).copied().collect()))
        })(),
        "rodrigues_inverse" => (|| {
            let m = array(fixtures, inputs, 0, 3)?;
            let m = [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]];
            let o = geometry::rodrigues_inverse(&m).map_err(kerr)?;
            Ok(row(o.rvec.iter().chain(o.jacobian.iter().flatten()).copied().collect()))
        })(),
        "project_points" | "project_points_jacobian" => (|| {
            let obj = pts3(&array(fixtures, inputs, 0, 3)?);
            let (r, t, cam, d) = (vec3(p, "rvec")?, vec3(p, "tvec")?, camera(p)?, dist(p)?);
            if kernel == "project_points" {
                let px = geometry::project_points(&obj, r, t, &cam, &d).map_err(kerr)?;
                Ok(table(px.iter().flat_map(|q| [q.x, q.y]).collect(), 2))
            } else {
                let (_, j) = geometry::project_points_jacobian(&obj, r, t, &cam, &d).map_err(kerr)?;
                let rows = 2 * obj.len();
                let width = j.len().checked_div(rows).unwrap_or(0);
                Ok(table(j, width))
            }
        })(),
        "undistort_points" => (|| {
            let px = pts2(&array(fixtures, inputs, 0, 2)?);
            let n = geometry::undistort_points(&px, &camera(p)?, &dist(p)?).map_err(kerr)?;
            Ok(table(n.iter().flat_map(|q| [q.x, q.y]).collect(), 2))
        })(),
        "solve_pnp" => (|| {
            let obj = pts3(&array(fixtures, inputs, 0, 3)?);
            let img = pts2(&array(fixtures, inputs, 1, 2)?);
            let (cam, d) = (camera(p)?, dist(p)?);
            let s = geometry::solve_pnp(&obj, &img, &cam, &d, &PnpParams::default()).map_err(kerr)?;
            let proj = geometry::project_points(&obj, s.pose.rvec, s.pose.tvec, &cam, &d).map_err(kerr)?;
            let mut v: Vec<f64> = s.pose.rvec.iter().chain(&s.pose.tvec).copied().collect();
            v.push(s.rms);
            v.extend(proj.iter().flat_map(|q| [q.x, q.y]));
            Ok(row(v))
        })(),
        "solve_pnp_ransac" => (|| {
            let obj = pts3(&array(fixtures, inputs, 0, 3)?);
            let img = pts2(&array(fixtures, inputs, 1, 2)?);
            let s = geometry::solve_pnp_ransac(&obj, &img, &camera(p)?, &dist(p)?, &RansacParams::default())
                .map_err(kerr)?;
            let mut v: Vec<f64> = s.solution.pose.rvec.iter().chain(&s.solution.pose.tvec).copied().collect();
            let mut mask = vec![0.0; obj.len()];
            for &i in &s.inliers {
                mask[i] = 1.0;
            }
            v.extend(mask);
            Ok(row(v))
        })(),
        _ => return None,
    };
    Some(out)
}
