//! Runs one manifest case: loads its inputs, reads its parameters, calls the Rust kernel.
//!
//! ```text
//! inputs  = [io::load(path) | io::read_npy_array(path)]      (PNG u8 grey, .npy of any depth)
//! params  = the case's JSON object, read by name (a missing or mistyped parameter is a failing case)
//! output  = kernel(inputs, params)  as Dense (any image / kernel table), Corners, or Points
//! ```

use std::path::Path;

use peregrine::kernels::color::{ChannelOrder, rgb_to_gray};
use peregrine::kernels::features::{self, Corner, GfttParams, SubPixParams};
use peregrine::kernels::filter::{self, ScharrParams, SobelParams};
use peregrine::kernels::hist::equalize_hist;
use peregrine::kernels::io::{self, AnyImage};
use peregrine::kernels::pyramid;
use peregrine::kernels::{Border, Depth, Image, Pixel, TermCriteria};
use serde_json::Value;

/// A dense array as f64, with the depth it was produced in.
#[derive(Debug, Clone)]
pub struct Dense {
    pub width: usize,
    pub height: usize,
    pub depth: Depth,
    pub data: Vec<f64>,
}

impl Dense {
    pub fn from_image<T: Pixel>(img: &Image<T>) -> Self {
        Dense {
            width: img.width(),
            height: img.height(),
            depth: T::DEPTH,
            data: img.as_slice().iter().map(|v| v.to_f64()).collect(),
        }
    }
}

/// What a kernel produced.
pub enum Output {
    Dense(Dense),
    Corners(Vec<Corner>),
    Points(Vec<glam::Vec2>),
    /// An optical-flow pyramid (levels and derivatives).
    Pyramid(super::flow::PyramidOut),
    /// Lucas-Kanade results.
    Flow(super::flow::FlowOut),
    /// SIFT keypoints and descriptors.
    Sift(super::run_sift::SiftOut),
}

pub type R<T> = Result<T, String>;

fn get<'a>(p: &'a Value, key: &str) -> R<&'a Value> {
    p.get(key).ok_or_else(|| format!("manifest: missing parameter {key:?}"))
}
pub fn f64_of(p: &Value, key: &str) -> R<f64> {
    get(p, key)?.as_f64().ok_or_else(|| format!("manifest: parameter {key:?} is not a number"))
}
pub fn i64_of(p: &Value, key: &str) -> R<i64> {
    get(p, key)?.as_i64().ok_or_else(|| format!("manifest: parameter {key:?} is not an integer"))
}
pub fn usize_of(p: &Value, key: &str) -> R<usize> {
    usize::try_from(i64_of(p, key)?).map_err(|_| format!("manifest: parameter {key:?} is negative"))
}
pub fn i32_of(p: &Value, key: &str) -> R<i32> {
    i32::try_from(i64_of(p, key)?).map_err(|_| format!("manifest: parameter {key:?} overflows i32"))
}
pub fn u32_of(p: &Value, key: &str) -> R<u32> {
    u32::try_from(i64_of(p, key)?).map_err(|_| format!("manifest: parameter {key:?} is not a u32"))
}
pub fn bool_of(p: &Value, key: &str) -> R<bool> {
    get(p, key)?.as_bool().ok_or_else(|| format!("manifest: parameter {key:?} is not a boolean"))
}
fn list_of(p: &Value, key: &str) -> R<Vec<f64>> {
    let v = get(p, key)?.as_array().ok_or_else(|| format!("manifest: parameter {key:?} is not a list"))?;
    v.iter().map(|x| x.as_f64().ok_or_else(|| format!("manifest: {key:?} holds a non-number"))).collect()
}
fn pair_of(p: &Value, key: &str) -> R<(i64, i64)> {
    match list_of(p, key)?.as_slice() {
        [a, b] if a.fract() == 0.0 && b.fract() == 0.0 => Ok((*a as i64, *b as i64)),
        other => Err(format!("manifest: parameter {key:?} = {other:?} is not an integer pair")),
    }
}
pub fn usize_pair(p: &Value, key: &str) -> R<(usize, usize)> {
    let (a, b) = pair_of(p, key)?;
    match (usize::try_from(a), usize::try_from(b)) {
        (Ok(a), Ok(b)) => Ok((a, b)),
        _ => Err(format!("manifest: parameter {key:?} has a negative entry")),
    }
}
pub fn border_of(p: &Value) -> R<Border> {
    match get(p, "border")?.as_str() {
        Some("reflect101") => Ok(Border::Reflect101),
        Some("reflect") => Ok(Border::Reflect),
        Some("replicate") => Ok(Border::Replicate),
        // cv2's filters pad BORDER_CONSTANT with 0 unless told otherwise; the generator never changes it.
        Some("constant") => Ok(Border::Constant(0.0)),
        other => Err(format!("manifest: unknown border {other:?}")),
    }
}
fn opt_of<T>(p: &Value, key: &str, f: impl Fn(&Value, &str) -> R<T>) -> R<Option<T>> {
    match get(p, key)? {
        Value::Null => Ok(None),
        _ => f(p, key).map(Some),
    }
}

/// Loads the case's inputs (paths relative to `fixtures/`).
pub fn load_input(fixtures: &Path, rel: &str) -> R<AnyImage> {
    io::load(fixtures.join(rel)).map_err(|e| format!("input {rel}: {e}"))
}

pub fn kerr(e: peregrine::kernels::Error) -> String {
    format!("kernel returned Err: {e}")
}

pub fn want_u8<'a>(img: &'a AnyImage, what: &str) -> R<&'a Image<u8>> {
    match img {
        AnyImage::U8(i) => Ok(i),
        other => Err(format!("{what}: expected a u8 input, got {:?}", other.depth())),
    }
}
fn want_f32<'a>(img: &'a AnyImage, what: &str) -> R<&'a Image<f32>> {
    match img {
        AnyImage::F32(i) => Ok(i),
        other => Err(format!("{what}: expected an f32 input, got {:?}", other.depth())),
    }
}

pub fn points_of(fixtures: &Path, rel: &str) -> R<Vec<glam::Vec2>> {
    let a = io::read_npy_array(fixtures.join(rel)).map_err(|e| format!("input {rel}: {e}"))?;
    if a.shape.last() != Some(&2) {
        return Err(format!("input {rel}: shape {:?} is not N×1×2", a.shape));
    }
    Ok(a.data.chunks_exact(2).map(|p| glam::Vec2::new(p[0] as f32, p[1] as f32)).collect())
}

fn sobel_params(p: &Value) -> R<SobelParams> {
    Ok(SobelParams {
        dx: u32_of(p, "dx")?,
        dy: u32_of(p, "dy")?,
        ksize: i32_of(p, "ksize")?,
        scale: f64_of(p, "scale")?,
        delta: f64_of(p, "delta")?,
        border: border_of(p)?,
    })
}

fn scharr_params(p: &Value) -> R<ScharrParams> {
    Ok(ScharrParams {
        dx: u32_of(p, "dx")?,
        dy: u32_of(p, "dy")?,
        scale: f64_of(p, "scale")?,
        delta: f64_of(p, "delta")?,
        border: border_of(p)?,
    })
}

macro_rules! dense {
    ($e:expr) => {
        Ok(Output::Dense(Dense::from_image(&$e.map_err(kerr)?)))
    };
}

/// Runs `kernel` on the case's inputs. `inputs` are the manifest paths.
pub fn run(fixtures: &Path, kernel: &str, p: &Value, inputs: &[String]) -> R<Output> {
    let first = || -> R<AnyImage> {
        let rel = inputs.first().ok_or("manifest: the case has no input")?;
        load_input(fixtures, rel)
    };
    match kernel {
        "gaussian_kernel" => {
            let k = filter::gaussian_kernel(usize_of(p, "ksize")?, f64_of(p, "sigma")?).map_err(kerr)?;
            Ok(Output::Dense(Dense { width: 1, height: k.len(), depth: Depth::F64, data: k }))
        }
        "rgb_to_gray" => {
            let rel = inputs.first().ok_or("manifest: the case has no input")?;
            let a = io::read_npy_array(fixtures.join(rel)).map_err(|e| format!("input {rel}: {e}"))?;
            let [h, w, 3] = a.shape[..] else {
                return Err(format!("input {rel}: shape {:?} is not H×W×3", a.shape));
            };
            let bytes: Vec<u8> = a.data.iter().map(|&v| v as u8).collect();
            dense!(rgb_to_gray(&bytes, w, h, w * 3, ChannelOrder::Bgr))
        }
        "equalize_hist" => dense!(equalize_hist(want_u8(&first()?, kernel)?.view())),
        "gaussian_blur" => {
            let (ks, sx, sy, b) =
                (usize_pair(p, "ksize")?, f64_of(p, "sigma_x")?, f64_of(p, "sigma_y")?, border_of(p)?);
            match first()? {
                AnyImage::U8(i) => dense!(filter::gaussian_blur(i.view(), ks, sx, sy, b)),
                AnyImage::U16(i) => dense!(filter::gaussian_blur(i.view(), ks, sx, sy, b)),
                AnyImage::F32(i) => dense!(filter::gaussian_blur(i.view(), ks, sx, sy, b)),
                other => Err(format!("gaussian_blur: unsupported input depth {:?}", other.depth())),
            }
        }
        "sep_filter_2d" => {
            let kx: Vec<f32> = list_of(p, "kernel_x")?.into_iter().map(|v| v as f32).collect();
            let ky: Vec<f32> = list_of(p, "kernel_y")?.into_iter().map(|v| v as f32).collect();
            let img = first()?;
            let src = want_f32(&img, kernel)?;
            dense!(filter::sep_filter_2d(src.view(), &kx, &ky, f64_of(p, "delta")? as f32, border_of(p)?))
        }
        "box_filter" => {
            let img = first()?;
            let src = want_f32(&img, kernel)?;
            dense!(filter::box_filter(src.view(), usize_pair(p, "ksize")?, bool_of(p, "normalize")?, border_of(p)?))
        }
        "sobel" | "scharr" => {
            let ddepth = get(p, "ddepth")?.as_str().unwrap_or("");
            let img = first()?;
            let sob = kernel == "sobel";
            match (ddepth, &img, sob) {
                ("i16", AnyImage::U8(i), true) => {
                    dense!(filter::sobel_i16(i.view(), &sobel_params(p)?))
                }
                ("i16", AnyImage::U8(i), false) => {
                    dense!(filter::scharr_i16(i.view(), &scharr_params(p)?))
                }
                ("f32", AnyImage::U8(i), true) => {
                    dense!(filter::sobel_f32(i.view(), &sobel_params(p)?))
                }
                ("f32", AnyImage::F32(i), true) => {
                    dense!(filter::sobel_f32(i.view(), &sobel_params(p)?))
                }
                ("f32", AnyImage::U8(i), false) => {
                    dense!(filter::scharr_f32(i.view(), &scharr_params(p)?))
                }
                ("f32", AnyImage::F32(i), false) => {
                    dense!(filter::scharr_f32(i.view(), &scharr_params(p)?))
                }
                (d, i, _) => Err(format!("{kernel}: no Rust entry point for {:?} -> {d:?}", i.depth())),
            }
        }
        "corner_harris" | "corner_min_eigen_val" => {
            let (bs, ks, b) = (usize_of(p, "block_size")?, i32_of(p, "ksize")?, border_of(p)?);
            let img = first()?;
            match (&img, kernel == "corner_harris") {
                (AnyImage::U8(i), true) => dense!(features::corner_harris(i.view(), bs, ks, f64_of(p, "k")?, b)),
                (AnyImage::F32(i), true) => dense!(features::corner_harris(i.view(), bs, ks, f64_of(p, "k")?, b)),
                (AnyImage::U8(i), false) => {
                    dense!(features::corner_min_eigen_val(i.view(), bs, ks, b))
                }
                (AnyImage::F32(i), false) => {
                    dense!(features::corner_min_eigen_val(i.view(), bs, ks, b))
                }
                (i, _) => Err(format!("{kernel}: unsupported input depth {:?}", i.depth())),
            }
        }
        "good_features_to_track" => {
            let gp = GfttParams {
                max_corners: i32_of(p, "max_corners")?,
                quality_level: f64_of(p, "quality_level")?,
                min_distance: f64_of(p, "min_distance")?,
                block_size: usize_of(p, "block_size")?,
                gradient_size: i32_of(p, "gradient_size")?,
                use_harris: bool_of(p, "use_harris")?,
                k: f64_of(p, "k")?,
            };
            let img = first()?;
            let mask = match inputs.get(1) {
                Some(rel) => Some(want_u8(&load_input(fixtures, rel)?, "mask")?.clone()),
                None => None,
            };
            let mv = mask.as_ref().map(|m| m.view());
            let c = match &img {
                AnyImage::U8(i) => features::good_features_to_track(i.view(), mv, &gp),
                AnyImage::F32(i) => features::good_features_to_track(i.view(), mv, &gp),
                i => return Err(format!("{kernel}: unsupported input depth {:?}", i.depth())),
            };
            Ok(Output::Corners(c.map_err(kerr)?))
        }
        "corner_sub_pix" => {
            let (zx, zy) = pair_of(p, "zero_zone")?;
            let sp = SubPixParams {
                win_size: usize_pair(p, "win_size")?,
                zero_zone: (zx as i32, zy as i32),
                criteria: TermCriteria {
                    max_count: opt_of(p, "max_count", u32_of)?,
                    epsilon: opt_of(p, "epsilon", f64_of)?,
                },
            };
            let img = first()?;
            let rel = inputs.get(1).ok_or("manifest: corner_sub_pix needs the start corners as 2nd input")?;
            let mut pts = points_of(fixtures, rel)?;
            match &img {
                AnyImage::U8(i) => features::corner_sub_pix(i.view(), &mut pts, &sp),
                AnyImage::F32(i) => features::corner_sub_pix(i.view(), &mut pts, &sp),
                i => return Err(format!("{kernel}: unsupported input depth {:?}", i.depth())),
            }
            .map_err(kerr)?;
            Ok(Output::Points(pts))
        }
        "pyr_down" | "pyr_up" => {
            let up = kernel == "pyr_up";
            match first()? {
                AnyImage::U8(i) if up => dense!(pyramid::pyr_up(i.view())),
                AnyImage::F32(i) if up => dense!(pyramid::pyr_up(i.view())),
                AnyImage::U8(i) => dense!(pyramid::pyr_down_border(i.view(), border_of(p)?)),
                AnyImage::F32(i) => dense!(pyramid::pyr_down_border(i.view(), border_of(p)?)),
                other => Err(format!("{kernel}: unsupported input depth {:?}", other.depth())),
            }
        }
        "build_optical_flow_pyramid" => super::flow::run_pyramid(fixtures, p, inputs),
        "calc_optical_flow_pyr_lk" => super::flow::run_lk(fixtures, p, inputs),
        "stereo_sgbm" => super::run_sgbm::run(fixtures, p, inputs),
        "sift" => super::run_sift::run(fixtures, p, inputs),
        other => super::run_pnp::run(fixtures, other, p, inputs)
            .or_else(|| super::run_stereo::run(fixtures, other, p, inputs))
            .unwrap_or_else(|| Err(format!("manifest: unknown kernel {other:?}"))),
    }
}

/// max |x| over the first input (for the `abs_vs_max_input` tolerance).
pub fn max_abs_input(fixtures: &Path, inputs: &[String]) -> R<f64> {
    let rel = inputs.first().ok_or("manifest: the case has no input")?;
    let img = load_input(fixtures, rel)?.to_f32();
    Ok(img.as_slice().iter().fold(0.0f64, |m, &v| m.max(f64::from(v).abs())))
}
