//! Golden dispatch for the stereo kernels (issue 6): `stereo_bm`, `filter_speckles`, `validate_disparity`,
//! `triangulate_points` (output N×3: X/W, Y/W, Z/W) and `reproject_image_to_3d` (H×W×3 f32).

use std::path::Path;

use peregrine::kernels::Depth;
use peregrine::kernels::Image;
use peregrine::kernels::io::AnyImage;
use peregrine::stereo::bm::{self, PreFilterType, StereoBmParams};
use peregrine::stereo::{postprocess, triangulate};
use serde_json::Value;

use super::run::{Dense, Output, R, i32_of, i64_of, load_input, usize_of, want_u8};

fn i16_in(img: AnyImage, what: &str) -> R<Image<i16>> {
    match img {
        AnyImage::I16(i) => Ok(i),
        other => Err(format!("{what}: expected i16, got {:?}", other.depth())),
    }
}

/// The BM parameters of a case, by their Rust names.
pub fn bm_params(p: &Value) -> R<StereoBmParams> {
    Ok(StereoBmParams {
        min_disparity: i32_of(p, "min_disparity")?,
        num_disparities: i32_of(p, "num_disparities")?,
        block_size: i32_of(p, "block_size")?,
        pre_filter_type: match p.get("pre_filter_type").and_then(Value::as_str) {
            Some("xsobel") => PreFilterType::XSobel,
            Some("normalized_response") => PreFilterType::NormalizedResponse,
            other => return Err(format!("manifest: unknown pre_filter_type {other:?}")),
        },
        pre_filter_size: i32_of(p, "pre_filter_size")?,
        pre_filter_cap: i32_of(p, "pre_filter_cap")?,
        texture_threshold: i32_of(p, "texture_threshold")?,
        uniqueness_ratio: i32_of(p, "uniqueness_ratio")?,
        speckle_window_size: i32_of(p, "speckle_window_size")?,
        speckle_range: i32_of(p, "speckle_range")?,
        disp12_max_diff: i32_of(p, "disp12_max_diff")?,
    })
}

/// Runs a stereo case; `None` when the kernel is not a stereo one.
pub fn run(fixtures: &Path, kernel: &str, p: &Value, inputs: &[String]) -> Option<R<Output>> {
    let load = |i: usize| -> R<AnyImage> {
        let rel = inputs.get(i).ok_or_else(|| format!("manifest: {kernel} needs input {i}"))?;
        load_input(fixtures, rel)
    };
    let kerr = |e: peregrine::stereo::Error| format!("{kernel}: {e}");
    let out = match kernel {
        "stereo_bm" => (|| {
            let (l, r) = (load(0)?, load(1)?);
            let (l, r) = (want_u8(&l, kernel)?, want_u8(&r, kernel)?);
            let d = bm::stereo_bm(l.view(), r.view(), &bm_params(p)?).map_err(kerr)?;
            Ok(Output::Dense(Dense::from_image(&d)))
        })(),
        "triangulate_points" => (|| {
            let mat = |i| -> R<[[f64; 4]; 3]> {
                let v = super::run_pnp::array(fixtures, inputs, i, 4)?;
                let rows: Vec<[f64; 4]> = v.chunks_exact(4).map(|r| [r[0], r[1], r[2], r[3]]).collect();
                <[[f64; 4]; 3]>::try_from(rows).map_err(|r| format!("{kernel}: a 3×4 matrix, got {} rows", r.len()))
            };
            let pts = |i| -> R<Vec<[f64; 2]>> {
                Ok(super::run_pnp::array(fixtures, inputs, i, 2)?.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
            };
            let h = triangulate::triangulate_points(&mat(0)?, &mat(1)?, &pts(2)?, &pts(3)?).map_err(kerr)?;
            let data: Vec<f64> = h.iter().flat_map(|x| [x[0] / x[3], x[1] / x[3], x[2] / x[3]]).collect();
            Ok(Output::Dense(Dense { width: 3, height: h.len(), depth: Depth::F64, data }))
        })(),
        "reproject_image_to_3d" => (|| {
            let disp = match load(0)? {
                AnyImage::F32(i) => i,
                other => return Err(format!("{kernel}: expected f32 disparity, got {:?}", other.depth())),
            };
            let q = p.get("q").and_then(Value::as_array).ok_or("manifest: q is not a list")?;
            let mut qm = [[0.0f64; 4]; 4];
            for (r, row) in q.iter().enumerate().take(4) {
                for (k, v) in row.as_array().ok_or("manifest: q row")?.iter().enumerate().take(4) {
                    qm[r][k] = v.as_f64().ok_or("manifest: q entry")?;
                }
            }
            let missing = p.get("handle_missing_values").and_then(Value::as_bool).unwrap_or(false);
            let xyz = triangulate::reproject_image_to_3d(disp.view(), &qm, missing).map_err(kerr)?;
            let data: Vec<f64> = xyz.iter().flatten().map(|&v| f64::from(v)).collect();
            Ok(Output::Dense(Dense { width: disp.width() * 3, height: disp.height(), depth: Depth::F32, data }))
        })(),
        "filter_speckles" => (|| {
            let mut d = i16_in(load(0)?, kernel)?;
            let nv = i16::try_from(i64_of(p, "new_val")?).map_err(|_| "new_val overflows i16".to_string())?;
            postprocess::filter_speckles(
                &mut d.view_mut(),
                nv,
                usize_of(p, "max_speckle_size")?,
                i32_of(p, "max_diff")?,
            )
            .map_err(kerr)?;
            Ok(Output::Dense(Dense::from_image(&d)))
        })(),
        "validate_disparity" => (|| {
            let mut d = i16_in(load(0)?, kernel)?;
            let c = i16_in(load(1)?, kernel)?;
            postprocess::validate_disparity(
                &mut d.view_mut(),
                c.view(),
                i32_of(p, "min_disparity")?,
                i32_of(p, "number_of_disparities")?,
                i32_of(p, "disp12_max_diff")?,
            )
            .map_err(kerr)?;
            Ok(Output::Dense(Dense::from_image(&d)))
        })(),
        _ => return None,
    };
    Some(out)
}
