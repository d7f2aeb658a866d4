//! `peregrine bench`: times the kernels of [`super::kernels::KERNELS`] and prints one JSON object per line.
//!
//! ```text
//! base = --image, else fixtures/inputs/bench.png, else the copy embedded in the binary; as u8 grey
//! for size in --sizes:    img = base if it already has that size, else resize_area(base, size)
//!   for t in --threads:   in a rayon pool of t threads (par::with_threads):
//!     for k in --kernels: runner = k.prepare(img); warm-up × --warmup; times = runner() × --runs
//!                         print {"kernel", "width", "height", "threads", "median_ms", "runs"}
//! with --stereo LEFT,RIGHT: the stereo entries leave the size loop and run once per thread count on that pair,
//!                         at its own size (printed as its width and height)
//! ```

use std::io::Write;
use std::path::PathBuf;

use peregrine::Image;
use peregrine::kernels::io;
use peregrine::kernels::par::with_threads;

use super::CliError;
use super::args::{parse_list, parse_sizes, parse_threads};
use super::kernels::{Family, KERNELS, KernelSpec, Runner, find, stereo_runner};
use super::resize::resize_area;

/// The default bench and demo photo (grey), embedded so the binary works from any directory.
pub const EMBEDDED_BENCH_PNG: &[u8] = include_bytes!("../../fixtures/inputs/bench.png");

/// Arguments of `peregrine bench`.
#[derive(Debug, clap::Args)]
#[command(after_help = BENCH_HELP)]
pub struct BenchArgs {
    /// Grey (or colour, converted) image to time on [default: fixtures/inputs/bench.png, else the embedded copy].
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Image sizes WxH, comma-separated; an image that already has a size is used as is, otherwise it is resized
    /// (area average when shrinking, bilinear when enlarging).
    #[arg(long, default_value = "640x480,1920x1080", value_parser = parse_sizes)]
    pub sizes: std::vec::Vec<(usize, usize)>,
    /// A rectified stereo pair for the stereo entries (`stereo_bm`, `stereo_sgbm`, `stereo_sgbm_3way`), timed at
    /// its own size instead of on the bench image and its copy shifted 8 px left.
    #[arg(long, value_name = "LEFT,RIGHT", value_parser = parse_pair)]
    pub stereo: Option<(PathBuf, PathBuf)>,
    /// Thread counts of the rayon pool, comma-separated.
    #[arg(long, default_value = "1,2", value_parser = parse_threads)]
    pub threads: std::vec::Vec<usize>,
    /// Kernels to time, comma-separated, or `all` (see --list).
    #[arg(long, default_value = "all")]
    pub kernels: String,
    /// Timed runs per kernel × size × threads (the median is reported).
    #[arg(long, default_value_t = 30)]
    pub runs: usize,
    /// Untimed runs before the timed ones.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Print one line `{"info": {...}}` (version, build profile, CPU features compiled in, CPU model) and exit.
    #[arg(long)]
    pub info: bool,
    /// List the kernel names and what each times, and exit.
    #[arg(long)]
    pub list: bool,
}

const BENCH_HELP: &str = "\
OUTPUT (a stable interface, one JSON object per line on stdout):
  {\"kernel\": NAME, \"width\": W, \"height\": H, \"threads\": T, \"median_ms\": M, \"runs\": N}
  median_ms is the median wall time of one call over N timed runs, after the warm-up runs.
  Each call is timed as a user would make it: the kernel allocates and returns its output inside the timed region.
  `--info` prints {\"info\": {\"peregrine\": VERSION, \"profile\": ..., \"target_features\": [...], \"cpu\": ...}}.

KERNELS: `peregrine bench --list` prints each name and the OpenCV call it matches (OpenCV defaults elsewhere).

EXAMPLES:
  peregrine bench --sizes 640x480 --threads 1 --kernels gaussian_blur_u8_5x5,sobel_dx_i16 --runs 50
  peregrine bench --kernels stereo_bm,stereo_sgbm --stereo left.png,right.png --runs 5";

/// `LEFT,RIGHT` → two paths.
fn parse_pair(s: &str) -> Result<(PathBuf, PathBuf), String> {
    match s.split_once(',') {
        Some((l, r)) if !l.is_empty() && !r.is_empty() && !r.contains(',') => Ok((l.into(), r.into())),
        _ => Err(format!("expected LEFT,RIGHT (two image paths), got {s:?}")),
    }
}

/// Loads the `--stereo` pair as grey images of one size.
pub fn stereo_pair(left: &PathBuf, right: &PathBuf) -> Result<(Image<u8>, Image<u8>), CliError> {
    let (l, r) = (io::load_gray_u8(left)?, io::load_gray_u8(right)?);
    if l.size() != r.size() {
        return Err(CliError::Usage(format!(
            "--stereo: {} is {}x{} but {} is {}x{}",
            left.display(),
            l.width(),
            l.height(),
            right.display(),
            r.width(),
            r.height()
        )));
    }
    Ok((l, r))
}

/// Loads the bench base image: `--image`, else `fixtures/inputs/bench.png`, else the embedded copy.
pub fn base_image(image: Option<&PathBuf>) -> Result<Image<u8>, CliError> {
    if let Some(p) = image {
        return Ok(io::load_gray_u8(p)?);
    }
    let candidates = [
        PathBuf::from("fixtures/inputs/bench.png"),
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/inputs/bench.png"),
    ];
    if let Some(p) = candidates.iter().find(|p| p.is_file()) {
        return Ok(io::load_gray_u8(p)?);
    }
    embedded_image()
}

/// Decodes the embedded bench photo.
pub fn embedded_image() -> Result<Image<u8>, CliError> {
    let img = image::load_from_memory(EMBEDDED_BENCH_PNG)
        .map_err(|e| CliError::Runtime(format!("embedded bench image cannot be decoded: {e}")))?;
    Ok(io::from_dynamic(&img)?.to_u8_saturating())
}

/// Build and machine facts, for the comparison report.
pub fn info() -> serde_json::Value {
    let mut feats = Vec::new();
    macro_rules! feat {
        ($($f:literal),*) => { $( if cfg!(target_feature = $f) { feats.push($f); } )* };
    }
    feat!("sse4.2", "avx", "avx2", "fma", "bmi2", "avx512f", "avx512bw", "neon");
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    serde_json::json!({ "info": {
        "peregrine": env!("CARGO_PKG_VERSION"),
        "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
        "target_arch": std::env::consts::ARCH,
        "target_features": feats,
        "cpu": cpu,
        "available_threads": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    }})
}

fn select(list: &str) -> Result<Vec<&'static KernelSpec>, CliError> {
    if list.trim() == "all" {
        return Ok(KERNELS.iter().collect());
    }
    parse_list(list, |name| {
        find(name).ok_or_else(|| {
            let names: Vec<_> = KERNELS.iter().map(|k| k.name).collect();
            format!("unknown kernel '{name}' (known: {})", names.join(", "))
        })
    })
    .map_err(CliError::Usage)
}

fn median_ms(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// Runs one kernel `runs` times after `warmup` runs in a pool of `threads` threads; returns the median in ms.
pub fn time_kernel(
    k: &KernelSpec,
    img: &Image<u8>,
    threads: usize,
    warmup: usize,
    runs: usize,
) -> Result<f64, CliError> {
    time_runner(k.name, || (k.prepare)(img), threads, warmup, runs)
}

/// Builds a runner with `prepare` (untimed) and times it as [`time_kernel`] does.
fn time_runner(
    name: &str,
    prepare: impl FnOnce() -> peregrine::Result<Runner> + Send,
    threads: usize,
    warmup: usize,
    runs: usize,
) -> Result<f64, CliError> {
    let r: peregrine::Result<f64> = with_threads(threads, || {
        let mut run = prepare()?;
        for _ in 0..warmup {
            run()?;
        }
        let mut times = Vec::with_capacity(runs);
        for _ in 0..runs {
            times.push(run()?.as_secs_f64() * 1e3);
        }
        Ok(median_ms(times))
    });
    r.map_err(|e| CliError::Runtime(format!("{name}: {e}")))
}

/// `peregrine bench`.
pub fn run(a: &BenchArgs) -> Result<(), CliError> {
    if a.info {
        println!("{}", info());
        return Ok(());
    }
    if a.list {
        for k in KERNELS {
            println!("{:<28} {:<8} {}", k.name, format!("{:?}", k.family).to_lowercase(), k.what);
        }
        return Ok(());
    }
    if a.runs == 0 {
        return Err(CliError::Usage("--runs must be at least 1".into()));
    }
    let mut kernels = select(&a.kernels)?;
    let pair = a.stereo.as_ref().map(|(l, r)| stereo_pair(l, r)).transpose()?;
    let on_pair: Vec<&KernelSpec> = match pair {
        Some(_) => kernels.iter().copied().filter(|k| k.family == Family::Stereo).collect(),
        None => Vec::new(),
    };
    kernels.retain(|k| !on_pair.iter().any(|p| p.name == k.name));
    let base = if kernels.is_empty() { None } else { Some(base_image(a.image.as_ref())?) };
    let mut out = std::io::stdout().lock();
    let mut emit = |name: &str, (w, h): (usize, usize), t: usize, m: f64| {
        let line = serde_json::json!({
            "kernel": name, "width": w, "height": h, "threads": t, "median_ms": m, "runs": a.runs,
        });
        writeln!(out, "{line}").and_then(|_| out.flush()).map_err(|e| CliError::Runtime(format!("stdout: {e}")))
    };
    if let Some(base) = &base {
        for &(w, h) in &a.sizes {
            let img = resize_area(base, w, h);
            for &t in &a.threads {
                for k in &kernels {
                    emit(k.name, (w, h), t, time_kernel(k, &img, t, a.warmup, a.runs)?)?;
                }
            }
        }
    }
    if let Some((left, right)) = &pair {
        for &t in &a.threads {
            for k in &on_pair {
                let prepare = || stereo_runner(k.name, left.clone(), right.clone());
                emit(k.name, left.size(), t, time_runner(k.name, prepare, t, a.warmup, a.runs)?)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_selection() {
        assert_eq!(median_ms(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median_ms(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(select("all").unwrap().len(), KERNELS.len());
        assert_eq!(select("sobel_dx_i16, equalize_hist").unwrap()[1].name, "equalize_hist");
        assert!(matches!(select("nope"), Err(CliError::Usage(_))));
    }

    #[test]
    fn embedded_image_decodes_as_grey() {
        let img = embedded_image().unwrap();
        assert!(img.width() > 0 && img.height() > 0);
    }

    #[test]
    fn kernel_names_are_unique() {
        for (i, k) in KERNELS.iter().enumerate() {
            assert!(KERNELS[..i].iter().all(|o| o.name != k.name), "duplicate {}", k.name);
        }
    }
}
