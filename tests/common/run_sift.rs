//! Golden dispatch of the SIFT family: `sift` runs `Sift::detect_and_compute` with the case's `nfeatures`.

use std::path::Path;

use peregrine::kernels::io::AnyImage;
use peregrine::kernels::sift::{Descriptors, KeyPoint, Sift, SiftParams};
use serde_json::Value;

use super::run::{Output, R, i64_of, load_input};

/// Keypoints and descriptors of one case.
pub struct SiftOut {
    pub keypoints: Vec<KeyPoint>,
    pub descriptors: Descriptors,
}

/// Runs a `sift` case.
pub fn run(fixtures: &Path, p: &Value, inputs: &[String]) -> R<Output> {
    let rel = inputs.first().ok_or("manifest: the case has no input")?;
    let AnyImage::U8(img) = load_input(fixtures, rel)? else {
        return Err(format!("sift: input {rel} is not u8"));
    };
    let nfeatures = i32::try_from(i64_of(p, "nfeatures")?).map_err(|e| format!("nfeatures: {e}"))?;
    let sift = Sift::new(SiftParams { nfeatures, ..Default::default() }).map_err(|e| e.to_string())?;
    let (keypoints, descriptors) = sift.detect_and_compute(img.view(), None).map_err(|e| e.to_string())?;
    Ok(Output::Sift(SiftOut { keypoints, descriptors }))
}
