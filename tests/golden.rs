//! Golden test: every case of `fixtures/manifest.json` against OpenCV 5.1's output.
//!
//! ```text
//! for case in manifest: got = kernel(inputs, params); check got against the golden with the case's tolerance
//! print the failures (case, worst element (x, y), got, want, difference) and a per-kernel summary
//! PEREGRINE_PARITY_REPORT=path.md  also writes the summary as a markdown table
//! ```
//!
//! The goldens are made by `fixtures/generate.py` (opencv-python-headless 5.1.0.95); this test reads committed
//! files only and needs no Python. The tolerances are defined in `fixtures/README.md` and implemented in
//! `tests/common/compare.rs`; every case carries its own tolerance and the reason for it. A case whose kernel
//! panics or returns an error is a failing case, never a skipped one. A new case is a manifest entry, not code.

mod common;

use std::collections::HashSet;
use std::time::Instant;

#[test]
fn golden_cases_match_opencv() {
    let fixtures = common::fixtures_dir();
    let cases = common::load_manifest().unwrap_or_else(|e| panic!("cannot read the manifest: {e}"));
    assert!(!cases.is_empty(), "the manifest lists no case");

    // Kernel stubs and bugs panic; report them as failing cases without a backtrace per case.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let start = Instant::now();
    let mut summary = common::Summary::new();
    let mut failures = Vec::new();
    let mut notes = Vec::new();
    let mut known = Vec::new();
    for case in &cases {
        let t = Instant::now();
        let v = common::run_case(&fixtures, case);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        summary.add(case, &v);
        if let Some(why) = &case.known_failure {
            if v.pass {
                failures.push(format!("FAIL {}: marked as a known failure but passes; remove the mark", case.name));
            } else {
                known.push(format!("known failure {} ({why}): {}", case.name, v.detail));
            }
        } else if !v.pass {
            failures.push(format!("FAIL {} ({ms:.0} ms): {}", case.name, v.detail));
        } else if !v.detail.is_empty() {
            notes.push(format!("note {}: {}", case.name, v.detail));
        }
    }
    std::panic::set_hook(hook);

    for n in &notes {
        println!("{n}");
    }
    for k in &known {
        println!("{k}");
    }
    for f in &failures {
        println!("{f}");
    }
    let table = summary.markdown();
    println!(
        "\nGolden parity vs OpenCV 5.1.0 ({} cases, {} failing, {} known failures, {:.1} s):\n{table}",
        cases.len(),
        failures.len(),
        known.len(),
        start.elapsed().as_secs_f64()
    );
    if let Ok(path) = std::env::var("PEREGRINE_PARITY_REPORT") {
        let text = format!(
            "Golden parity against OpenCV 5.1.0 (`cargo test --test golden`): {} cases, {} passing, {} known \
             failures (listed below the table).\n\n{table}\n{}\n",
            cases.len(),
            cases.len() - failures.len() - known.len(),
            known.len(),
            known.iter().map(|k| format!("- {k}")).collect::<Vec<_>>().join("\n")
        );
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("cannot write {path}: {e}"));
    }
    assert!(
        failures.is_empty(),
        "{} of {} golden cases fail:\n{}",
        failures.len(),
        cases.len(),
        failures.iter().map(|f| f.split(':').next().unwrap_or(f)).collect::<Vec<_>>().join("\n")
    );
}

/// The manifest itself: unique names, every file present, every tolerance known and explained.
#[test]
fn manifest_is_well_formed() {
    let fixtures = common::fixtures_dir();
    let cases = common::load_manifest().unwrap_or_else(|e| panic!("cannot read the manifest: {e}"));
    let mut names = HashSet::new();
    let known = [
        "exact",
        "ulp",
        "abs_vs_max_input",
        "rel",
        "rtol",
        "abs_vs_max_output",
        "corner_list",
        "subpix_px",
        "pyramid",
        "lk_points",
        "abs",
        "pnp_pose_exact",
        "pnp_pose_noisy",
        "pnp_ransac",
        "match_list",
        "inlier_jaccard",
        "sift",
    ];
    let mut problems = Vec::new();
    for c in &cases {
        if !names.insert(c.name.as_str()) {
            problems.push(format!("{}: duplicate name", c.name));
        }
        if !known.contains(&c.tolerance.kind.as_str()) {
            problems.push(format!("{}: unknown tolerance kind {}", c.name, c.tolerance.kind));
        }
        if c.tolerance.reason.trim().is_empty() {
            problems.push(format!("{}: tolerance without a reason", c.name));
        }
        if !(c.tolerance.value >= 0.0 && c.tolerance.value.is_finite()) {
            problems.push(format!("{}: tolerance value {}", c.name, c.tolerance.value));
        }
        for f in c
            .inputs
            .iter()
            .chain([&c.output])
            .chain(c.output_quality.as_ref())
            .chain(c.output_deriv.as_ref())
            .chain(c.output_sizes.as_ref())
            .chain(c.output_status.as_ref())
            .chain(c.output_err.as_ref())
        {
            if !fixtures.join(f).is_file() {
                problems.push(format!("{}: missing file {f}", c.name));
            }
        }
    }
    let kernels: HashSet<&str> = cases.iter().map(|c| c.kernel.as_str()).collect();
    for k in [
        "rgb_to_gray",
        "equalize_hist",
        "gaussian_kernel",
        "gaussian_blur",
        "sep_filter_2d",
        "sobel",
        "scharr",
        "box_filter",
        "corner_harris",
        "corner_min_eigen_val",
        "good_features_to_track",
        "corner_sub_pix",
        "pyr_down",
        "pyr_up",
        "build_optical_flow_pyramid",
        "calc_optical_flow_pyr_lk",
        "bf_knn_match",
        "bf_cross_check",
        "find_homography",
    ] {
        if !kernels.contains(k) {
            problems.push(format!("no case for kernel {k}"));
        }
    }
    assert!(problems.is_empty(), "manifest problems:\n{}", problems.join("\n"));
}
