//! Golden dispatch for the stereo kernels (issue 6): `stereo_bm`, `filter_speckles`, `validate_disparity`.

use std::path::Path;

use peregrine::kernels::Image;
use peregrine::kernels::io::AnyImage;
use peregrine::stereo::bm::{self, PreFilterType, StereoBmParams};
use peregrine::stereo::postprocess;
use serde_json::Value;

use super::run::{Dense, Output, R, i64_of, load_input, usize_of};

fn i32_p(p: &Value, key: &str) -> R<i32> {
    i32::try_from(i64_of(p, key)?).map_err(|_| format!("manifest: {key:?} overflows i32"))
}

fn u8_in(img: AnyImage, what: &str) -> R<Image<u8>> {
    match img {
        AnyImage::U8(i) => Ok(i),
        other => Err(format!("{what}: expected u8, got {:?}", other.depth())),
    }
}

fn i16_in(img: AnyImage, what: &str) -> R<Image<i16>> {
    match img {
        AnyImage::I16(i) => Ok(i),
        other => Err(format!("{what}: expected i16, got {:?}", other.depth())),
    }
}

/// The BM parameters of a case, by their Rust names.
pub fn bm_params(p: &Value) -> R<StereoBmParams> {
    Ok(StereoBmParams {
        min_disparity: i32_p(p, "min_disparity")?,
        num_disparities: i32_p(p, "num_disparities")?,
        block_size: i32_p(p, "block_size")?,
        pre_filter_type: match p.get("pre_filter_type").and_then(Value::as_str) {
            Some("xsobel") => PreFilterType::XSobel,
            Some("normalized_response") => PreFilterType::NormalizedResponse,
            other => return Err(format!("manifest: unknown pre_filter_type {other:?}")),
        },
        pre_filter_size: i32_p(p, "pre_filter_size")?,
        pre_filter_cap: i32_p(p, "pre_filter_cap")?,
        texture_threshold: i32_p(p, "texture_threshold")?,
        uniqueness_ratio: i32_p(p, "uniqueness_ratio")?,
        speckle_window_size: i32_p(p, "speckle_window_size")?,
        speckle_range: i32_p(p, "speckle_range")?,
        disp12_max_diff: i32_p(p, "disp12_max_diff")?,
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
            let (l, r) = (u8_in(load(0)?, kernel)?, u8_in(load(1)?, kernel)?);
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
                i32_p(p, "max_diff")?,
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
                i32_p(p, "min_disparity")?,
                i32_p(p, "number_of_disparities")?,
                i32_p(p, "disp12_max_diff")?,
            )
            .map_err(kerr)?;
            Ok(Output::Dense(Dense::from_image(&d)))
        })(),
        _ => return None,
    };
    Some(out)
}
