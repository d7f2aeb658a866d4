//! Command-line front end: argument parsing, dispatch and the error/exit-code policy.
//!
//! ```text
//! parse args (clap)        -- usage error: "error: …" on one line, exit 2
//! run the subcommand       -- library or I/O error: "error: …" on one line, exit 1
//! ```
//! Parameter *validity* (even ksize, sigma ≤ 0 with ksize 0, block size 0...) is decided by the library: the CLI
//! passes values through and prints the library's error, so the CLI and the library accept the same inputs.

pub mod args;
pub mod bench;
pub mod demo;
pub mod draw;
pub mod kernels;
pub mod matching;
pub mod ops;
pub mod output;
pub mod pnp;
pub mod resize;
pub mod sift;
pub mod stereo;
pub mod tof;
pub mod tof_plot;
pub mod track;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// An error the program reports before exiting.
#[derive(Debug)]
pub enum CliError {
    /// Bad command line (exit code 2).
    Usage(String),
    /// The work failed: unreadable file, parameter refused by the library... (exit code 1).
    Runtime(String),
}

impl From<peregrine::Error> for CliError {
    fn from(e: peregrine::Error) -> Self {
        CliError::Runtime(e.to_string())
    }
}

/// Pure-Rust computer vision, validated against OpenCV 5.1.
#[derive(Debug, Parser)]
#[command(name = "peregrine", version, about, propagate_version = true)]
#[command(after_help = "Run `peregrine <COMMAND> --help` for each command's flags and an example.\n\
EXIT CODES: 0 success, 1 runtime error (unreadable file, parameter refused by the library), 2 usage error.")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Convert an image to grey (OpenCV's BGR2GRAY formula for colour files); .npy input keeps its dtype.
    Gray(ops::GrayArgs),
    /// Histogram equalization (cv2.equalizeHist), u8 input.
    Equalize(ops::EqualizeArgs),
    /// Gaussian blur (cv2.GaussianBlur), u8 / u16 / f32 input.
    Blur(ops::BlurArgs),
    /// Sobel derivative (cv2.Sobel) to i16 or f32.
    Sobel(ops::SobelArgs),
    /// Scharr derivative (cv2.Scharr) to i16 or f32.
    Scharr(ops::ScharrArgs),
    /// Harris corner response (cv2.cornerHarris), f32 output.
    Harris(ops::HarrisArgs),
    /// Minimum-eigenvalue corner response (cv2.cornerMinEigenVal), f32 output.
    MinEig(ops::MinEigArgs),
    /// Good features to track (cv2.goodFeaturesToTrack), optionally refined with cv2.cornerSubPix.
    Corners(ops::CornersArgs),
    /// Image pyramid step down (cv2.pyrDown), u8 / f32 input.
    PyrDown(track::PyrDownArgs),
    /// Track points from PREV to NEXT with pyramidal Lucas-Kanade (cv2.calcOpticalFlowPyrLK).
    Track(track::TrackArgs),
    /// Camera pose from 3-D/2-D correspondences (cv2.solvePnP, or cv2.solvePnPRansac with --ransac).
    Pnp(pnp::PnpArgs),
    /// SIFT keypoints and descriptors (cv2.SIFT_create()), as JSON; optional descriptors .npy and drawing.
    Sift(sift::SiftArgs),
    /// Match the SIFT features of two images (cv2.BFMatcher + ratio test or cross-check), optional RANSAC homography.
    Match(matching::MatchArgs),
    /// Time the kernels; prints one JSON object per line (see `peregrine bench --help`).
    Bench(bench::BenchArgs),
    /// Run the whole pipeline on the embedded photo and write PNGs to a folder.
    Demo(demo::DemoArgs),
    /// Simulators: `peregrine sim tof` writes a time-of-flight sequence folder.
    #[command(subcommand)]
    Sim(tof::SimCommand),
    /// Time-of-flight localizer: `peregrine tof map` and `peregrine tof locate`.
    #[command(subcommand)]
    Tof(tof::TofCommand),
    /// Stereo disparity (cv2.StereoBM) of a rectified pair, or the sparse matcher on given points.
    Stereo(stereo::StereoArgs),
}

/// The long `--version` text: version, build profile and the CPU features compiled in.
fn long_version() -> &'static str {
    let info = bench::info();
    let feats = info["info"]["target_features"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str()).collect::<Vec<_>>().join(" "));
    let s = format!(
        "{}\nprofile: {}\ntarget features: {}",
        env!("CARGO_PKG_VERSION"),
        info["info"]["profile"].as_str().unwrap_or("?"),
        feats.unwrap_or_default()
    );
    Box::leak(s.into_boxed_str())
}

fn dispatch(cmd: Command) -> Result<(), CliError> {
    match cmd {
        Command::Gray(a) => ops::gray(&a),
        Command::Equalize(a) => ops::equalize(&a),
        Command::Blur(a) => ops::blur(&a),
        Command::Sobel(a) => ops::sobel(&a),
        Command::Scharr(a) => ops::scharr(&a),
        Command::Harris(a) => ops::harris(&a),
        Command::MinEig(a) => ops::min_eig(&a),
        Command::Corners(a) => ops::corners(&a),
        Command::PyrDown(a) => track::pyr_down(&a),
        Command::Track(a) => track::track(&a),
        Command::Pnp(a) => pnp::run(&a),
        Command::Sift(a) => sift::run(&a),
        Command::Match(a) => matching::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Demo(a) => demo::run(&a),
        Command::Sim(tof::SimCommand::Tof(a)) => tof::sim_tof(&a),
        Command::Tof(tof::TofCommand::Map(a)) => tof::tof_map(&a),
        Command::Tof(tof::TofCommand::Locate(a)) => tof::tof_locate(&a),
        Command::Stereo(a) => stereo::run(&a),
    }
}

/// Parses the command line, runs the command and maps errors to one stderr line and an exit code.
pub fn run() -> ExitCode {
    // A panic is a bug (every caller-input problem is an Err): report it on one line, without a backtrace, and
    // keep Rust's panic exit code 101 so that scripts and tests can tell it from exit codes 1 and 2.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        eprintln!("error: internal error (a bug, please report it): {msg}{at}");
    }));
    let matches = match Cli::command().long_version(long_version()).try_get_matches() {
        Ok(m) => m,
        Err(e) => return clap_exit(e),
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => return clap_exit(e),
    };
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Usage(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(CliError::Runtime(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
    }
}

/// Help and version go to stdout with exit 0; a parse error becomes one `error: …` line and exit 2.
fn clap_exit(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            eprint!("{}", e.render());
            ExitCode::from(2)
        }
        _ => {
            // clap's message is several lines; keep its first sentence plus an indented list that may follow
            // it ("required arguments were not provided:\n  <INPUT>"), up to the first blank line.
            let text = e.to_string();
            let mut lines = text.lines().skip_while(|l| l.trim().is_empty());
            let first = lines.next().unwrap_or("error: invalid command line");
            let mut msg = first.strip_prefix("error: ").unwrap_or(first).to_string();
            if msg.ends_with(':') {
                let rest: Vec<&str> = lines.take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
                msg = format!("{} {}", msg, rest.join(", "));
            }
            eprintln!("error: {msg} (see --help)");
            ExitCode::from(2)
        }
    }
}
