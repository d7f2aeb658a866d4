//! Golden dispatch for the stereo kernels (issue 6): `stereo_bm`, `filter_speckles`, `validate_disparity`.

use std::path::Path;

use peregrine::kernels::Image;
use peregrine::kernels::io::AnyImage;
use peregrine::stereo::bm::{self, PreFilterType, StereoBmParams};
use peregrine::stereo::postprocess;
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
