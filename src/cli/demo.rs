//! `peregrine demo`: the whole grey → corners pipeline on the embedded photo, with a progress bar on stderr.
//!
//! ```text
//! img = embedded fixtures/inputs/bench.png (grey)      (or --image FILE)
//! gray.png, equalized.png, blur_5x5.png, sobel_dx.png (|dx|), harris.png, min_eig.png   (min..max → 0..255)
//! corners = goodFeaturesToTrack(img, 500, 0.01, 7) → cornerSubPix((5,5), (-1,-1), (30, 0.01))
//! corners.png (overlay: red = integer GFTT corners, green = refined), corners.json
//! tof: simulate the laboratory (180 mapping frames, 40 test frames), map, localize (invariant variant),
//!      print the metrics, tof_top_view.png (see `tof::demo_tof`)
//! ```
//! Each step prints its result and time on stdout.

use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use peregrine::Border;
use peregrine::kernels::features::{self};
use peregrine::kernels::filter::{self, SobelParams};
use peregrine::kernels::hist::equalize_hist;
use peregrine::kernels::io::{self, AnyImage};

use super::CliError;
use super::bench::{base_image, embedded_image};
use super::draw::Canvas;
use super::kernels::{bench_gftt_params, bench_subpix_params};
use super::ops::corners_json;
use super::output::{PngScale, to_png_u8};

/// Arguments of `peregrine demo`.
#[derive(Debug, clap::Args)]
#[command(after_help = "EXAMPLE:\n  peregrine demo --out demo-out/\n\n\
Writes gray.png, equalized.png, blur_5x5.png, sobel_dx.png, harris.png, min_eig.png, corners.png, corners.json
and tof_top_view.png (the time-of-flight localizer on the simulated laboratory).")]
pub struct DemoArgs {
    /// Folder for the outputs (created if missing).
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Run on this image instead of the embedded photo.
    #[arg(long)]
    pub image: Option<PathBuf>,
}

/// `peregrine demo`.
pub fn run(a: &DemoArgs) -> Result<(), CliError> {
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::Runtime(format!("{}: {e}", a.out.display())))?;
    let steps = 9;
    let pb = ProgressBar::new(steps);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}") {
        pb.set_style(style);
    }
    let say = |msg: String| pb.suspend(|| println!("{msg}"));
    let save = |name: &str, img: &AnyImage| -> Result<(), CliError> {
        io::save_png(a.out.join(name), &to_png_u8(img, PngScale::Auto))?;
        Ok(())
    };
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;

    pb.set_message("grey");
    let img = match &a.image {
        Some(_) => base_image(a.image.as_ref())?,
        None => embedded_image()?,
    };
    let (w, h) = img.size();
    say(format!("input: {w}x{h} grey"));
    save("gray.png", &AnyImage::U8(img.clone()))?;
    pb.inc(1);

    pb.set_message("equalizeHist");
    let t = Instant::now();
    let eq = equalize_hist(img.view())?;
    say(format!("equalizeHist: {:.3} ms", ms(t)));
    save("equalized.png", &AnyImage::U8(eq))?;
    pb.inc(1);

    pb.set_message("GaussianBlur 5x5");
    let t = Instant::now();
    let bl = filter::gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101)?;
    say(format!("GaussianBlur 5x5: {:.3} ms", ms(t)));
    save("blur_5x5.png", &AnyImage::U8(bl))?;
    pb.inc(1);

    pb.set_message("Sobel dx");
    let t = Instant::now();
    let dx = filter::sobel_i16(img.view(), &SobelParams::default())?;
    say(format!("Sobel dx (i16): {:.3} ms", ms(t)));
    io::save_png(a.out.join("sobel_dx.png"), &to_png_u8(&AnyImage::I16(dx), PngScale::Abs))?;
    pb.inc(1);

    pb.set_message("cornerHarris");
    let t = Instant::now();
    let hr = features::corner_harris(img.view(), 3, 3, 0.04, Border::Reflect101)?;
    let hmax = hr.as_slice().iter().copied().fold(f32::NEG_INFINITY, f32::max);
    say(format!("cornerHarris 3/3/0.04: {:.3} ms, max response {hmax:.3e}", ms(t)));
    save("harris.png", &AnyImage::F32(hr))?;
    pb.inc(1);

    pb.set_message("cornerMinEigenVal");
    let t = Instant::now();
    let me = features::corner_min_eigen_val(img.view(), 3, 3, Border::Reflect101)?;
    let mmax = me.as_slice().iter().copied().fold(f32::NEG_INFINITY, f32::max);
    say(format!("cornerMinEigenVal 3/3: {:.3} ms, max response {mmax:.3e}", ms(t)));
    save("min_eig.png", &AnyImage::F32(me))?;
    pb.inc(1);

    pb.set_message("goodFeaturesToTrack");
    let t = Instant::now();
    let found = features::good_features_to_track(img.view(), None, &bench_gftt_params())?;
    say(format!("goodFeaturesToTrack 500/0.01/7: {} corners, {:.3} ms", found.len(), ms(t)));
    pb.inc(1);

    pb.set_message("cornerSubPix");
    let start: Vec<glam::Vec2> = found.iter().map(|c| glam::Vec2::new(c.x, c.y)).collect();
    let mut refined = start.clone();
    let t = Instant::now();
    features::corner_sub_pix(img.view(), &mut refined, &bench_subpix_params())?;
    let moved = start.iter().zip(&refined).map(|(a, b)| a.distance(*b)).fold(0f32, f32::max);
    say(format!("cornerSubPix (5,5): {:.3} ms, largest shift {moved:.3} px", ms(t)));
    let s: Vec<(f32, f32)> = start.iter().map(|p| (p.x, p.y)).collect();
    let r: Vec<(f32, f32)> = refined.iter().map(|p| (p.x, p.y)).collect();
    let mut canvas = Canvas::from_gray(&img);
    canvas.mark_points(&s, [255, 40, 40]);
    for &(x, y) in &r {
        canvas.put(x.round() as i64, y.round() as i64, [40, 255, 40]);
    }
    canvas.save_png(&a.out.join("corners.png"))?;
    let json_path = a.out.join("corners.json");
    std::fs::write(&json_path, corners_json(&r).to_string())
        .map_err(|e| CliError::Runtime(format!("{}: {e}", json_path.display())))?;
    pb.inc(1);

    pb.set_message("ToF localizer (simulated laboratory)");
    let t = Instant::now();
    let m = super::tof::demo_tof(&a.out)?;
    say(format!("ToF localizer, simulate + map + localize: {:.0} ms, metrics {m}", ms(t)));
    pb.inc(1);
    pb.finish_and_clear();
    say(format!("wrote 8 PNGs and corners.json to {}", a.out.display()));
    Ok(())
}
