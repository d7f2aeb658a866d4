//! The image subcommands: each mirrors one library call, with flags named after OpenCV's parameters and
//! defaulting to OpenCV's defaults (where OpenCV has none, the default is stated in the flag's help).
//!
//! ```text
//! img = io::load(input)                 // colour → grey (OpenCV BGR2GRAY); .npy keeps its dtype
//! out = kernel(img, flags)              // the library validates every parameter
//! write out (--out .png|.npy) or print a JSON summary; corners print {"corners": [[x, y], ...]}
//! ```

use std::path::PathBuf;

use peregrine::kernels::features::{self, GfttParams, SubPixParams};
use peregrine::kernels::filter::{self, ScharrParams, SobelParams};
use peregrine::kernels::io::{self, AnyImage};
use peregrine::kernels::{TermCriteria, hist};
use peregrine::{Border, Image};

use super::CliError;
use super::args::{parse_border, parse_i32_pair, parse_usize_pair};
use super::draw::Canvas;
use super::output::{PngScale, check_png, emit, out_kind, to_png_u8};

/// Input and output flags shared by the image subcommands.
#[derive(Debug, clap::Args)]
pub struct IoArgs {
    /// Input: an image file (PNG, JPEG, TIFF, ...; colour is converted to grey) or a .npy array (u8, u16, f32).
    pub input: PathBuf,
    /// Output file: .png writes an 8-bit image (see --png-scale), .npy writes the array with its own dtype.
    /// Without --out a JSON summary (size, dtype, min, max, mean) is printed.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// How .png output maps values that are not 8-bit (.npy output is never scaled).
    #[arg(long, value_enum, default_value = "auto")]
    pub png_scale: PngScale,
}

impl IoArgs {
    /// Checks `--out` before loading, then loads the input.
    pub(crate) fn load(&self) -> Result<AnyImage, CliError> {
        if let Some(o) = &self.out {
            out_kind(o)?;
        }
        Ok(io::load(&self.input)?)
    }
    pub(crate) fn emit(&self, img: &AnyImage) -> Result<(), CliError> {
        emit(img, self.out.as_ref(), self.png_scale)
    }
}

fn depth_error(what: &str, accepted: &str, img: &AnyImage) -> CliError {
    CliError::Runtime(format!("{what} takes {accepted} input, got {}", super::output::dtype_name(img)))
}

/// `peregrine gray` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine gray photo.jpg --out gray.png")]
pub struct GrayArgs {
    #[command(flatten)]
    io: IoArgs,
}

/// `peregrine gray`: writes the grey image the other commands see (16-bit and float inputs keep their depth
/// in .npy; in .png they follow --png-scale).
pub fn gray(a: &GrayArgs) -> Result<(), CliError> {
    let img = a.io.load()?;
    a.io.emit(&img)
}

/// `peregrine equalize` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine equalize photo.png --out eq.png")]
pub struct EqualizeArgs {
    #[command(flatten)]
    io: IoArgs,
}

/// `peregrine equalize`: `cv2.equalizeHist` (u8 only).
pub fn equalize(a: &EqualizeArgs) -> Result<(), CliError> {
    match a.io.load()? {
        AnyImage::U8(i) => a.io.emit(&AnyImage::U8(hist::equalize_hist(i.view())?)),
        other => Err(depth_error("equalizeHist", "u8", &other)),
    }
}

/// `peregrine blur` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLES:\n  peregrine blur photo.png --ksize 5 --out blur.png\n  \
peregrine blur photo.png --ksize 0 --sigma 1.6 --border replicate --out blur.npy")]
pub struct BlurArgs {
    #[command(flatten)]
    io: IoArgs,
    /// Kernel size N or W,H (odd; 0 = from sigma). OpenCV has no default: 5 here.
    #[arg(long, default_value = "5", value_parser = parse_usize_pair)]
    ksize: (usize, usize),
    /// sigmaX (0 = from ksize).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    sigma: f64,
    /// sigmaY (0 = same as sigmaX).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    sigma_y: f64,
    /// Border: reflect101 | reflect | replicate | constant[:v].
    #[arg(long, default_value = "reflect101", value_parser = parse_border)]
    border: Border,
}

/// `peregrine blur`: `cv2.GaussianBlur` on u8, u16 or f32.
pub fn blur(a: &BlurArgs) -> Result<(), CliError> {
    let g = |img: &AnyImage| -> Result<AnyImage, CliError> {
        let (k, sx, sy, b) = (a.ksize, a.sigma, a.sigma_y, a.border);
        Ok(match img {
            AnyImage::U8(i) => AnyImage::U8(filter::gaussian_blur(i.view(), k, sx, sy, b)?),
            AnyImage::U16(i) => AnyImage::U16(filter::gaussian_blur(i.view(), k, sx, sy, b)?),
            AnyImage::F32(i) => AnyImage::F32(filter::gaussian_blur(i.view(), k, sx, sy, b)?),
            other => return Err(depth_error("GaussianBlur", "u8, u16 or f32", other)),
        })
    };
    let out = g(&a.io.load()?)?;
    a.io.emit(&out)
}

/// Output depth of the derivative commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DerivDepth {
    /// CV_16S (u8 input only).
    I16,
    /// CV_32F.
    F32,
}

/// Flags shared by `sobel` and `scharr` besides the aperture.
#[derive(Debug, clap::Args)]
pub struct DerivArgs {
    #[command(flatten)]
    io: IoArgs,
    /// Order of the x derivative.
    #[arg(long, default_value_t = 1)]
    dx: u32,
    /// Order of the y derivative.
    #[arg(long, default_value_t = 0)]
    dy: u32,
    /// Factor applied to the result.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    scale: f64,
    /// Value added to the result.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    delta: f64,
    /// Border: reflect101 | reflect | replicate | constant[:v].
    #[arg(long, default_value = "reflect101", value_parser = parse_border)]
    border: Border,
    /// Output depth (ddepth): i16 (CV_16S, u8 input only) or f32 (CV_32F) [default: i16 for u8 input, f32 for f32].
    #[arg(long, value_enum)]
    depth: Option<DerivDepth>,
}

/// `peregrine sobel` arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "EXAMPLE:\n  peregrine sobel photo.png --dx 1 --dy 0 --ksize 3 --out dx.png --png-scale abs\n  \
peregrine sobel photo.png --dx 0 --dy 1 --depth f32 --out dy.npy"
)]
pub struct SobelArgs {
    #[command(flatten)]
    d: DerivArgs,
    /// Aperture: 1, 3, 5, 7 (-1 = Scharr).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    ksize: i32,
}

/// `peregrine scharr` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine scharr photo.png --dx 0 --dy 1 --out dy.npy")]
pub struct ScharrArgs {
    #[command(flatten)]
    d: DerivArgs,
}

/// Runs a derivative given the i16 and f32 (u8 and f32 input) variants of the kernel.
fn deriv(
    d: &DerivArgs,
    what: &str,
    i16_u8: impl Fn(&Image<u8>) -> peregrine::Result<Image<i16>>,
    f32_u8: impl Fn(&Image<u8>) -> peregrine::Result<Image<f32>>,
    f32_f32: impl Fn(&Image<f32>) -> peregrine::Result<Image<f32>>,
) -> Result<(), CliError> {
    let img = d.io.load()?;
    let out = match (&img, d.depth) {
        (AnyImage::U8(i), None | Some(DerivDepth::I16)) => AnyImage::I16(i16_u8(i)?),
        (AnyImage::U8(i), Some(DerivDepth::F32)) => AnyImage::F32(f32_u8(i)?),
        (AnyImage::F32(i), None | Some(DerivDepth::F32)) => AnyImage::F32(f32_f32(i)?),
        (AnyImage::F32(_), Some(DerivDepth::I16)) => {
            return Err(CliError::Runtime(format!(
                "{what}: --depth i16 needs u8 input, got float32 (use --depth f32)"
            )));
        }
        (other, _) => return Err(depth_error(what, "u8 or f32", other)),
    };
    d.io.emit(&out)
}

/// `peregrine sobel`: `cv2.Sobel`.
pub fn sobel(a: &SobelArgs) -> Result<(), CliError> {
    let d = &a.d;
    let p = SobelParams { dx: d.dx, dy: d.dy, ksize: a.ksize, scale: d.scale, delta: d.delta, border: d.border };
    deriv(
        d,
        "Sobel",
        |i| filter::sobel_i16(i.view(), &p),
        |i| filter::sobel_f32(i.view(), &p),
        |i| filter::sobel_f32(i.view(), &p),
    )
}

/// `peregrine scharr`: `cv2.Scharr`.
pub fn scharr(a: &ScharrArgs) -> Result<(), CliError> {
    let d = &a.d;
    let p = ScharrParams { dx: d.dx, dy: d.dy, scale: d.scale, delta: d.delta, border: d.border };
    deriv(
        d,
        "Scharr",
        |i| filter::scharr_i16(i.view(), &p),
        |i| filter::scharr_f32(i.view(), &p),
        |i| filter::scharr_f32(i.view(), &p),
    )
}

/// `peregrine harris` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine harris photo.png --block-size 3 --ksize 3 --k 0.04 --out harris.npy")]
pub struct HarrisArgs {
    #[command(flatten)]
    io: IoArgs,
    /// Neighbourhood size (blockSize). OpenCV has no default: 3 here.
    #[arg(long, default_value_t = 3)]
    block_size: usize,
    /// Sobel aperture (-1 = Scharr). OpenCV has no default: 3 here.
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    ksize: i32,
    /// Harris free parameter. OpenCV has no default: 0.04 here.
    #[arg(long, default_value_t = 0.04, allow_negative_numbers = true)]
    k: f64,
    /// Border: reflect101 | reflect | replicate | constant[:v].
    #[arg(long, default_value = "reflect101", value_parser = parse_border)]
    border: Border,
}

/// `peregrine harris`: `cv2.cornerHarris` (u8 or f32 input, f32 output).
pub fn harris(a: &HarrisArgs) -> Result<(), CliError> {
    let out = match a.io.load()? {
        AnyImage::U8(i) => features::corner_harris(i.view(), a.block_size, a.ksize, a.k, a.border)?,
        AnyImage::F32(i) => features::corner_harris(i.view(), a.block_size, a.ksize, a.k, a.border)?,
        other => return Err(depth_error("cornerHarris", "u8 or f32", &other)),
    };
    a.io.emit(&AnyImage::F32(out))
}

/// `peregrine min-eig` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine min-eig photo.png --block-size 3 --ksize 3 --out mineig.png")]
pub struct MinEigArgs {
    #[command(flatten)]
    io: IoArgs,
    /// Neighbourhood size (blockSize). OpenCV has no default: 3 here.
    #[arg(long, default_value_t = 3)]
    block_size: usize,
    /// Sobel aperture (-1 = Scharr).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    ksize: i32,
    /// Border: reflect101 | reflect | replicate | constant[:v].
    #[arg(long, default_value = "reflect101", value_parser = parse_border)]
    border: Border,
}

/// `peregrine min-eig`: `cv2.cornerMinEigenVal` (u8 or f32 input, f32 output).
pub fn min_eig(a: &MinEigArgs) -> Result<(), CliError> {
    let out = match a.io.load()? {
        AnyImage::U8(i) => features::corner_min_eigen_val(i.view(), a.block_size, a.ksize, a.border)?,
        AnyImage::F32(i) => features::corner_min_eigen_val(i.view(), a.block_size, a.ksize, a.border)?,
        other => return Err(depth_error("cornerMinEigenVal", "u8 or f32", &other)),
    };
    a.io.emit(&AnyImage::F32(out))
}

/// `peregrine corners` arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "OUTPUT: one JSON object on stdout, {\"corners\": [[x, y], ...]}, strongest first.\n\n\
EXAMPLES:\n  peregrine corners photo.png --max-corners 500 --min-distance 7\n  \
peregrine corners photo.png --max-corners 200 --subpix --subpix-win 5,5 --draw corners.png")]
pub struct CornersArgs {
    /// Input: an image file (colour is converted to grey) or a .npy array (u8 or f32).
    input: PathBuf,
    /// Maximum corners, strongest first (0 = no limit).
    #[arg(long, default_value_t = GfttParams::default().max_corners, allow_negative_numbers = true)]
    max_corners: i32,
    /// Minimum accepted quality, as a fraction of the best corner's response.
    #[arg(long, default_value_t = GfttParams::default().quality_level, allow_negative_numbers = true)]
    quality_level: f64,
    /// Minimum Euclidean distance between returned corners.
    #[arg(long, default_value_t = GfttParams::default().min_distance, allow_negative_numbers = true)]
    min_distance: f64,
    /// Neighbourhood size of the covariance sums.
    #[arg(long, default_value_t = GfttParams::default().block_size)]
    block_size: usize,
    /// Sobel aperture of the gradients.
    #[arg(long, default_value_t = GfttParams::default().gradient_size, allow_negative_numbers = true)]
    gradient_size: i32,
    /// Use the Harris response instead of the minimum eigenvalue.
    #[arg(long)]
    use_harris: bool,
    /// Harris free parameter (with --use-harris).
    #[arg(long, default_value_t = GfttParams::default().k, allow_negative_numbers = true)]
    k: f64,
    /// 8-bit mask image (same size): corners only where it is non-zero.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// Refine the corners with cornerSubPix (implied by any --subpix-* or --criteria-* flag).
    #[arg(long)]
    subpix: bool,
    /// cornerSubPix half window N or W,H: the window is (2W+1)×(2H+1) [default: 5,5].
    #[arg(long, value_parser = parse_usize_pair)]
    subpix_win: Option<(usize, usize)>,
    /// cornerSubPix half dead zone N or W,H; -1,-1 = none [default: -1,-1].
    #[arg(long, value_parser = parse_i32_pair, allow_hyphen_values = true)]
    subpix_zero_zone: Option<(i32, i32)>,
    /// cornerSubPix maximum iterations [default: 30].
    #[arg(long)]
    criteria_count: Option<u32>,
    /// cornerSubPix minimum step [default: 0.01].
    #[arg(long, allow_negative_numbers = true)]
    criteria_eps: Option<f64>,
    /// Draw the corners over the input into this RGB .png (red circles with a cross).
    #[arg(long)]
    draw: Option<PathBuf>,
}

/// `peregrine corners`: `cv2.goodFeaturesToTrack`, then `cv2.cornerSubPix` if asked.
pub fn corners(a: &CornersArgs) -> Result<(), CliError> {
    if let Some(d) = &a.draw {
        check_png("--draw", d)?;
    }
    let img = io::load(&a.input)?;
    let mask = a.mask.as_ref().map(io::load_gray_u8).transpose()?;
    let params = GfttParams {
        max_corners: a.max_corners,
        quality_level: a.quality_level,
        min_distance: a.min_distance,
        block_size: a.block_size,
        gradient_size: a.gradient_size,
        use_harris: a.use_harris,
        k: a.k,
    };
    let refine = a.subpix
        || a.subpix_win.is_some()
        || a.subpix_zero_zone.is_some()
        || a.criteria_count.is_some()
        || a.criteria_eps.is_some();
    let d = SubPixParams::default();
    let sp = SubPixParams {
        win_size: a.subpix_win.unwrap_or(d.win_size),
        zero_zone: a.subpix_zero_zone.unwrap_or(d.zero_zone),
        criteria: TermCriteria {
            max_count: a.criteria_count.or(d.criteria.max_count),
            epsilon: a.criteria_eps.or(d.criteria.epsilon),
        },
    };
    let mv = mask.as_ref().map(|m| m.view());
    let pts = match &img {
        AnyImage::U8(i) => detect(i, mv, &params, refine.then_some(&sp))?,
        AnyImage::F32(i) => detect(i, mv, &params, refine.then_some(&sp))?,
        other => return Err(depth_error("goodFeaturesToTrack", "u8 or f32", other)),
    };
    println!("{}", corners_json(&pts));
    if let Some(d) = &a.draw {
        let mut canvas = Canvas::from_gray(&to_png_u8(&img, PngScale::Auto));
        canvas.mark_points(&pts, [255, 32, 32]);
        canvas.save_png(d)?;
    }
    Ok(())
}

/// GFTT then optional sub-pixel refinement; returns (x, y) pairs.
pub fn detect<T: features::CornerInput>(
    img: &Image<T>,
    mask: Option<peregrine::ImageView<'_, u8>>,
    params: &GfttParams,
    subpix: Option<&SubPixParams>,
) -> peregrine::Result<Vec<(f32, f32)>> {
    let found = features::good_features_to_track(img.view(), mask, params)?;
    let mut pts: Vec<glam::Vec2> = found.iter().map(|c| glam::Vec2::new(c.x, c.y)).collect();
    if let Some(sp) = subpix {
        features::corner_sub_pix(img.view(), &mut pts, sp)?;
    }
    Ok(pts.iter().map(|p| (p.x, p.y)).collect())
}

/// `{"corners": [[x, y], ...]}`.
pub fn corners_json(pts: &[(f32, f32)]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = pts.iter().map(|&(x, y)| serde_json::json!([x, y])).collect();
    serde_json::json!({ "corners": list })
}
