//! The golden harness: reads `fixtures/manifest.json`, runs every case, compares, summarises.
//!
//! ```text
//! for case in manifest:
//!     output  = run(case.kernel, load(case.inputs), case.params)      (a panic or an Err is a failing case)
//!     verdict = compare(output, load(case.output), case.tolerance)
//! summary per (kernel, tolerance): cases, passed, worst measured error in the tolerance's units
//! ```

pub mod compare;
pub mod compare_pnp;
pub mod compare_sift;
pub mod flow;
pub mod run;
pub mod run_match;
pub mod run_pnp;
pub mod run_sgbm;
pub mod run_sift;
pub mod run_stereo;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use compare::{Measure, Tolerance, Verdict};
use peregrine::kernels::io;
use serde::Deserialize;

/// One manifest entry.
#[derive(Debug, Clone, Deserialize)]
pub struct Case {
    pub name: String,
    pub kernel: String,
    pub params: serde_json::Value,
    pub inputs: Vec<String>,
    pub output: String,
    pub tolerance: Tolerance,
    #[serde(default)]
    pub output_quality: Option<String>,
    /// Set on a case that is known not to meet its tolerance yet: the measured figure and why. The case still runs;
    /// the test reports it and fails if it starts passing (so the mark cannot go stale).
    /// `build_optical_flow_pyramid`: the derivatives and the level sizes.
    #[serde(default)]
    pub output_deriv: Option<String>,
    #[serde(default)]
    pub output_sizes: Option<String>,
    /// `calc_optical_flow_pyr_lk`: OpenCV's status and err.
    #[serde(default)]
    pub output_status: Option<String>,
    #[serde(default)]
    pub output_err: Option<String>,
    #[serde(default)]
    pub known_failure: Option<String>,
    /// `sift`: OpenCV's descriptors.
    #[serde(default)]
    pub output_descriptors: Option<String>,
}

/// `fixtures/` of this repository.
pub fn fixtures_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

/// Reads the manifest (a JSON list of cases).
pub fn load_manifest() -> Result<Vec<Case>, String> {
    let path = fixtures_dir().join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

fn read_golden(fixtures: &Path, rel: &str) -> Result<io::NpyArray, String> {
    io::read_npy_array(fixtures.join(rel)).map_err(|e| format!("golden {rel}: {e}"))
}

fn evaluate(fixtures: &Path, case: &Case) -> Verdict {
    if let Some(v) = run_match::evaluate(fixtures, case) {
        return v;
    }
    let got = match run::run(fixtures, &case.kernel, &case.params, &case.inputs) {
        Ok(g) => g,
        Err(e) => return Verdict::fail(e),
    };
    let want = match read_golden(fixtures, &case.output) {
        Ok(w) => w,
        Err(e) => return Verdict::fail(e),
    };
    match got {
        run::Output::Dense(d) => {
            let max_in = if case.tolerance.kind == "abs_vs_max_input" {
                match run::max_abs_input(fixtures, &case.inputs) {
                    Ok(m) => Some(m),
                    Err(e) => return Verdict::fail(e),
                }
            } else {
                None
            };
            compare::dense(&d, &want, &case.tolerance, max_in)
        }
        run::Output::Corners(c) => {
            let Some(qrel) = &case.output_quality else {
                return Verdict::fail("manifest: corner case without output_quality".into());
            };
            match read_golden(fixtures, qrel) {
                Ok(q) => compare::corners(&c, &want, &q, &case.tolerance),
                Err(e) => Verdict::fail(e),
            }
        }
        run::Output::Points(p) => compare::subpix(&p, &want, &case.tolerance),
        run::Output::Pyramid(g) => {
            let (Some(d), Some(s)) = (&case.output_deriv, &case.output_sizes) else {
                return Verdict::fail("manifest: pyramid case without output_deriv/output_sizes".into());
            };
            match (read_golden(fixtures, d), read_golden(fixtures, s)) {
                (Ok(d), Ok(s)) => flow::compare_pyramid(&g, &want, &d, &s),
                (Err(e), _) | (_, Err(e)) => Verdict::fail(e),
            }
        }
        run::Output::Flow(f) => flow::compare_lk(fixtures, &f, &want, case),
        run::Output::Sift(s) => match case.output_descriptors.as_deref().map(|d| read_golden(fixtures, d)) {
            Some(Ok(d)) => compare_sift::compare(&s, &want, &d, &case.tolerance),
            Some(Err(e)) => Verdict::fail(e),
            None => Verdict::fail("manifest: sift case without output_descriptors".into()),
        },
    }
}

/// Runs one case, turning a panic into a failing verdict.
pub fn run_case(fixtures: &Path, case: &Case) -> Verdict {
    match catch_unwind(AssertUnwindSafe(|| evaluate(fixtures, case))) {
        Ok(v) => v,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(non-string panic)".into());
            Verdict::fail(format!("kernel panicked: {msg}"))
        }
    }
}

/// One line of the summary table.
#[derive(Default)]
pub struct Row {
    pub cases: usize,
    pub passed: usize,
    unmeasured: usize,
    dense_worst: Option<f64>,
    corners: Option<(usize, usize, f64)>,
    subpix: Option<(f64, f64)>,
    /// min status agreement, min fraction within value, max px, max err diff, common points, total points.
    flow: Option<(f64, f64, f64, f64, usize)>,
    /// min recall, min precision, max count error, max descriptor median, max p95.
    sift: Option<(f64, f64, f64, f64, f64)>,
}

impl Row {
    pub fn add(&mut self, v: &Verdict) {
        self.cases += 1;
        self.passed += usize::from(v.pass);
        match v.measure {
            Measure::Dense(w) => self.dense_worst = Some(self.dense_worst.map_or(w, |o: f64| o.max(w))),
            Measure::Corners { bad_ranks, swaps, overlap } => {
                let (b, s, o) = self.corners.unwrap_or((0, 0, 1.0));
                self.corners = Some((b + bad_ranks, s + swaps, o.min(overlap)));
            }
            Measure::SubPix { max, median } => {
                let (m, d) = self.subpix.unwrap_or((0.0, 0.0));
                self.subpix = Some((m.max(max), d.max(median)));
            }
            Measure::Flow { status_agree, within, max_px, max_err, common } => {
                let (a, w, m, e, c) = self.flow.unwrap_or((1.0, 1.0, 0.0, 0.0, 0));
                self.flow = Some((a.min(status_agree), w.min(within), m.max(max_px), e.max(max_err), c + common));
            }
            Measure::Sift { recall, precision, count_err, median, p95 } => {
                let (r, p, c, m, q) = self.sift.unwrap_or((1.0, 1.0, 0.0, 0.0, 0.0));
                self.sift = Some((r.min(recall), p.min(precision), c.max(count_err), m.max(median), q.max(p95)));
            }
            Measure::None => self.unmeasured += 1,
        }
    }

    fn worst(&self, kind: &str) -> String {
        let note = if self.unmeasured > 0 { format!(" ({} not measured)", self.unmeasured) } else { String::new() };
        self.measured(kind) + &note
    }

    fn measured(&self, kind: &str) -> String {
        if let Some(w) = self.dense_worst {
            return match kind {
                "exact" => format!("{w}"),
                "ulp" => format!("{w} ulp"),
                _ => format!("{w:.2e}"),
            };
        }
        if let Some((b, s, o)) = self.corners {
            return format!("min overlap {:.2}%, {s} near-tie swaps, {b} bad ranks", o * 100.0);
        }
        if let Some((a, w, m, e, c)) = self.flow {
            return format!(
                "min status agreement {:.2}%, min within {:.2}%, max {m:.2e} px, max Δerr {e:.2e} ({c} common points)",
                a * 100.0,
                w * 100.0
            );
        }
        if let Some((m, d)) = self.subpix {
            return format!("max {m:.2e} px, median {d:.2e} px");
        }
        if let Some((r, p, c, m, q)) = self.sift {
            let (r, p, c) = (r * 100.0, p * 100.0, c * 100.0);
            return format!(
                "min recall {r:.2}%, min precision {p:.2}%, count ±{c:.2}%, desc median ≤ {m:.2}, p95 ≤ {q:.2}"
            );
        }
        "none".into()
    }
}

fn limit_text(t: &Tolerance) -> String {
    match t.kind.as_str() {
        "exact" => "exact".into(),
        "ulp" => format!("≤ {} ulp", t.value),
        "abs_vs_max_input" => format!("abs ≤ {:e}·max|x|", t.value),
        "rel" => format!("abs ≤ {:e}·max(1, max|want|)", t.value),
        "rtol" => format!("|Δ| ≤ {:e}·max(1, |want|) per element", t.value),
        "abs_vs_max_output" => format!("abs ≤ {:e}·max|want|", t.value),
        "corner_list" => format!(
            "same list/order; swaps only if |Δr| < {:e}·max r; overlap ≥ {}%",
            t.value,
            t.min_overlap.unwrap_or(1.0) * 100.0
        ),
        "subpix_px" => format!("max ≤ {:e} px, median ≤ {:e} px", t.value, t.median.unwrap_or(f64::INFINITY)),
        "pyramid" => "same levels; levels and derivatives exact".into(),
        "lk_points" => format!(
            "status ≥ {}%; {}% ≤ {:e} px, max ≤ {:e} px; Δerr ≤ {:e}",
            t.status_agree.unwrap_or(1.0) * 100.0,
            t.frac.unwrap_or(1.0) * 100.0,
            t.value,
            t.max_px.unwrap_or(0.0),
            t.err_abs.unwrap_or(0.0)
        ),
        "sift" => {
            let x = |k: &str| t.extra.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            format!(
                "recall ≥ {}%, precision ≥ {}% ({} px, {}% size, {}°); count ±{}%; desc L2 median ≤ {}, p95 ≤ {}",
                x("min_recall") * 100.0,
                x("min_precision") * 100.0,
                t.value,
                x("size_rel") * 100.0,
                x("angle_deg"),
                x("count_rel") * 100.0,
                x("desc_median"),
                x("desc_p95")
            )
        }
        k => k.to_string(),
    }
}

/// The per-(kernel, tolerance) summary, in manifest order.
pub struct Summary {
    keys: Vec<(String, String, String)>,
    rows: BTreeMap<(String, String, String), Row>,
}

impl Summary {
    pub fn new() -> Self {
        Summary { keys: Vec::new(), rows: BTreeMap::new() }
    }

    pub fn add(&mut self, case: &Case, v: &Verdict) {
        let key = (case.kernel.clone(), case.tolerance.kind.clone(), limit_text(&case.tolerance));
        if !self.rows.contains_key(&key) {
            self.keys.push(key.clone());
        }
        self.rows.entry(key).or_default().add(v);
    }

    /// The summary as a markdown table.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| kernel | tolerance | cases | pass | worst measured (tolerance units) |\n|---|---|---|---|---|\n",
        );
        for key in &self.keys {
            let r = &self.rows[key];
            let cell = |t: &str| t.replace('|', "\\|");
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                key.0,
                cell(&key.2),
                r.cases,
                r.passed,
                cell(&r.worst(&key.1))
            ));
        }
        s
    }
}
