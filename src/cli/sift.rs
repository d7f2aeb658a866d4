//! `peregrine sift`: SIFT keypoints (and optionally descriptors) of one image, as `cv2.SIFT_create()`.

use std::path::PathBuf;

use peregrine::kernels::io;
use peregrine::kernels::sift::{DESCRIPTOR_SIZE, KeyPoint, Sift, SiftParams};

use super::CliError;
use super::draw::Canvas;
use super::output::check_png;

/// Arguments of `peregrine sift`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example: peregrine sift photo.png --nfeatures 500 --descriptors desc.npy --draw kp.png\n\
Prints {\"keypoints\": [{\"x\",\"y\",\"size\",\"angle\",\"response\",\"octave\"}, ...]} (input-pixel coordinates, \
OpenCV's octave encoding); --descriptors writes an N×128 f32 .npy in the same order.")]
pub struct SiftArgs {
    /// Input image file (colour is converted to grey) or a u8 .npy array.
    input: PathBuf,
    /// Keep the N strongest keypoints (0 = all).
    #[arg(long, default_value_t = SiftParams::default().nfeatures, allow_negative_numbers = true)]
    nfeatures: i32,
    /// Write the descriptors (N×128 f32) to this .npy file.
    #[arg(long)]
    descriptors: Option<PathBuf>,
    /// Draw the keypoints (circles of their size with an orientation line) into this PNG.
    #[arg(long)]
    draw: Option<PathBuf>,
}

/// The JSON of a keypoint list.
pub fn keypoints_json(kps: &[KeyPoint]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = kps
        .iter()
        .map(|k| {
            serde_json::json!({"x": k.x, "y": k.y, "size": k.size, "angle": k.angle, "response": k.response,
                               "octave": k.octave})
        })
        .collect();
    serde_json::json!({ "keypoints": list })
}

/// Runs `peregrine sift`.
pub fn run(a: &SiftArgs) -> Result<(), CliError> {
    if let Some(d) = &a.draw {
        check_png("--draw", d)?;
    }
    let img = io::load_gray_u8(&a.input)?;
    let sift = Sift::new(SiftParams { nfeatures: a.nfeatures, ..Default::default() })?;
    let (kps, desc) = if a.descriptors.is_some() {
        let (k, d) = sift.detect_and_compute(img.view(), None)?;
        (k, Some(d))
    } else {
        (sift.detect(img.view(), None)?, None)
    };
    println!("{}", keypoints_json(&kps));
    if let (Some(path), Some(d)) = (&a.descriptors, &desc) {
        io::write_npy_array(path, &[d.rows() as u64, DESCRIPTOR_SIZE as u64], &d.data)?;
    }
    if let Some(path) = &a.draw {
        let mut canvas = Canvas::from_gray(&img);
        for k in &kps {
            let r = (k.size * 0.5).max(1.0);
            canvas.circle(k.x, k.y, r.round() as i64, [32, 255, 32]);
            let t = k.angle.to_radians();
            canvas.line(k.x, k.y, k.x + r * t.cos(), k.y + r * t.sin(), [255, 32, 32]);
        }
        canvas.save_png(path)?;
    }
    Ok(())
}
