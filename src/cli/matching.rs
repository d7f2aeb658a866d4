//! `peregrine match`: SIFT on two images, brute-force L2 matching (ratio test or cross-check), optional RANSAC
//! homography and a side-by-side drawing.
//!
//! ```text
//! (kp_a, d_a), (kp_b, d_b) = sift(A), sift(B)
//! matches = cross_check ? BFMatcher(L2, crossCheck).match(d_a, d_b) : ratio_test(knnMatch(d_a, d_b, 2), ratio)
//! if --homography: H, mask = findHomography(kp_a[matches.query], kp_b[matches.train], RANSAC)
//! print {"matches": [[query, train, distance]...], "homography": [[...]x3] | null, "inliers": [match indices]}
//! ```

use std::path::PathBuf;

use glam::Vec2;
use peregrine::kernels::homography::{HomographyMethod, RansacParams, find_homography};
use peregrine::kernels::io;
use peregrine::kernels::matching::{BfMatcher, DMatch, Norm, ratio_test};
use peregrine::kernels::sift::{DESCRIPTOR_SIZE, Sift, SiftParams};
use peregrine::kernels::{Image, ImageView};

use super::CliError;
use super::draw::Canvas;
use super::output::check_png;

/// Arguments of `peregrine match`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example: peregrine match a.png b.png --ratio 0.75 --homography --draw matches.png\n\
Prints {\"matches\": [[query, train, distance], ...], \"homography\": [[...],[...],[...]] | null, \
\"inliers\": [indices into matches]} (query = keypoint of IMAGE_A, train = keypoint of IMAGE_B, SIFT order).")]
pub struct MatchArgs {
    /// First image (query); colour is converted to grey.
    image_a: PathBuf,
    /// Second image (train).
    image_b: PathBuf,
    /// Lowe's ratio: keep a match when its distance is below RATIO × the second-best distance.
    #[arg(long, default_value_t = 0.75)]
    ratio: f64,
    /// Keep mutual nearest neighbours (cv2.BFMatcher(crossCheck=True)) instead of the ratio test.
    #[arg(long)]
    cross_check: bool,
    /// Fit a homography to the matches with RANSAC (3 px, 0.995, 2000 iterations).
    #[arg(long)]
    homography: bool,
    /// Draw both images side by side with a line per match (green: inlier, red: outlier) into this PNG.
    #[arg(long)]
    draw: Option<PathBuf>,
}

fn desc_view(d: &peregrine::kernels::sift::Descriptors) -> Result<ImageView<'_, f32>, CliError> {
    Ok(ImageView::from_slice(&d.data, DESCRIPTOR_SIZE, d.rows())?)
}

/// Runs `peregrine match`.
pub fn run(a: &MatchArgs) -> Result<(), CliError> {
    if let Some(d) = &a.draw {
        check_png("--draw", d)?;
    }
    let (ia, ib) = (io::load_gray_u8(&a.image_a)?, io::load_gray_u8(&a.image_b)?);
    let sift = Sift::new(SiftParams::default())?;
    let (ka, da) = sift.detect_and_compute(ia.view(), None)?;
    let (kb, db) = sift.detect_and_compute(ib.view(), None)?;
    let matches: Vec<DMatch> = if ka.is_empty() || kb.is_empty() {
        Vec::new()
    } else if a.cross_check {
        BfMatcher::new(Norm::L2, true).match_(desc_view(&da)?, desc_view(&db)?)?
    } else {
        let knn = BfMatcher::default().knn_match(desc_view(&da)?, desc_view(&db)?, 2)?;
        ratio_test(&knn, a.ratio)?
    };
    let (mut h, mut inliers) = (None, Vec::new());
    if a.homography && matches.len() >= 4 {
        let src: Vec<Vec2> = matches.iter().map(|m| Vec2::new(ka[m.query].x, ka[m.query].y)).collect();
        let dst: Vec<Vec2> = matches.iter().map(|m| Vec2::new(kb[m.train].x, kb[m.train].y)).collect();
        // Degenerate matches (e.g. all on a line) give no homography rather than an error, as cv2 returns None.
        if let Ok(fit) = find_homography(&src, &dst, HomographyMethod::Ransac(RansacParams::default())) {
            inliers = (0..matches.len()).filter(|&i| fit.inliers[i]).collect();
            h = Some(fit.h);
        }
    }
    let list: Vec<serde_json::Value> =
        matches.iter().map(|m| serde_json::json!([m.query, m.train, m.distance])).collect();
    println!("{}", serde_json::json!({"matches": list, "homography": h, "inliers": inliers}));
    if let Some(path) = &a.draw {
        draw(&ia, &ib, &ka, &kb, &matches, a.homography.then_some(&inliers), path)?;
    }
    Ok(())
}

fn draw(
    ia: &Image<u8>,
    ib: &Image<u8>,
    ka: &[peregrine::kernels::sift::KeyPoint],
    kb: &[peregrine::kernels::sift::KeyPoint],
    matches: &[DMatch],
    inliers: Option<&Vec<usize>>,
    path: &std::path::Path,
) -> Result<(), CliError> {
    let (w, h) = (ia.width() + ib.width(), ia.height().max(ib.height()));
    let both = Image::from_fn(w, h, |x, y| {
        if x < ia.width() { ia.get(x, y).unwrap_or(0) } else { ib.get(x - ia.width(), y).unwrap_or(0) }
    });
    let mut canvas = Canvas::from_gray(&both);
    let off = ia.width() as f32;
    let mut is_in = vec![inliers.is_none(); matches.len()];
    for &i in inliers.into_iter().flatten() {
        is_in[i] = true;
    }
    for (m, &good) in matches.iter().zip(&is_in) {
        let (p, q) = (&ka[m.query], &kb[m.train]);
        let color = if good { [32, 230, 32] } else { [230, 40, 40] };
        canvas.line(p.x, p.y, q.x + off, q.y, color);
        canvas.circle(p.x, p.y, 3, color);
        canvas.circle(q.x + off, q.y, 3, color);
    }
    Ok(canvas.save_png(path)?)
}
