//! The 27 NIST StRD nonlinear regression problems, each from both certified starts, solved with
//! `peregrine_kernels::optim::LevenbergMarquardt`; and a comparison with scipy's MINPACK (`least_squares(method="lm")`).
//!
//! ```text
//! for each problem P in fixtures/nist/*.dat, for start in {1, 2}:
//!     x = start; LM(residuals = f(b, x) − y, Jacobian by forward-mode dual numbers (exact to rounding))
//!     digits = min over parameters of −log10(|b − b_cert| / |b_cert|)      (capped at 11: NIST prints 11 digits)
//!     require digits ≥ 6, unless (P, start) is in EXPECTED_FAILURES (with the measured figure)
//! print the table problem × start: digits (ours, MINPACK's from fixtures/scipy_lm/nist_minpack.json)
//! ```
//!
//! Tolerance: the issue's bar of 6 significant digits of every certified parameter, never loosened. Solver
//! settings: all three tolerances 1e-15 and up to 20000 iterations (the hard problems, MGH10 and Bennett5, creep).
//!
//! The scipy comparison: for the problems where MINPACK reaches ≥ 6 digits, our final cost must not exceed
//! MINPACK's by more than 1e-9 relative plus the rounding floor `‖r‖·√m·4ε·max|y|` (both are minima of the same
//! f64 function; the floor is the cost change that rounding the residuals themselves can make, which only matters
//! for the near-exact Lanczos1/2 fits whose cost is ~7e-26).

use std::fmt::Write as _;
use std::path::PathBuf;

use peregrine_kernels::optim::{LeastSquaresProblem, LevenbergMarquardt, LmParams};

const N: usize = 9; // largest parameter count (ENSO)

/// A forward-mode dual number with up to 9 partial derivatives.
#[derive(Clone, Copy, Debug)]
struct D {
    v: f64,
    d: [f64; N],
}

impl D {
    fn c(v: f64) -> D {
        D { v, d: [0.0; N] }
    }
    fn var(v: f64, j: usize) -> D {
        let mut d = [0.0; N];
        d[j] = 1.0;
        D { v, d }
    }
    fn chain(self, v: f64, dv: f64) -> D {
        let mut d = self.d;
        d.iter_mut().for_each(|e| *e *= dv);
        D { v, d }
    }
    fn exp(self) -> D {
        let e = self.v.exp();
        self.chain(e, e)
    }
    fn ln(self) -> D {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    fn cos(self) -> D {
        self.chain(self.v.cos(), -self.v.sin())
    }
    fn sin(self) -> D {
        self.chain(self.v.sin(), self.v.cos())
    }
    fn atan(self) -> D {
        self.chain(self.v.atan(), 1.0 / (1.0 + self.v * self.v))
    }
    fn powf(self, p: f64) -> D {
        self.chain(self.v.powf(p), p * self.v.powf(p - 1.0))
    }
    /// self^p with p a dual: exp(p·ln self).
    fn pow(self, p: D) -> D {
        (p * self.ln()).exp()
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $body:expr) => {
        impl std::ops::$tr for D {
            type Output = D;
            fn $f(self, o: D) -> D {
                #[allow(clippy::redundant_closure_call)]
                ($body)(self, o)
            }
        }
        impl std::ops::$tr<f64> for D {
            type Output = D;
            fn $f(self, o: f64) -> D {
                #[allow(clippy::redundant_closure_call)]
                ($body)(self, D::c(o))
            }
        }
        impl std::ops::$tr<D> for f64 {
            type Output = D;
            fn $f(self, o: D) -> D {
                #[allow(clippy::redundant_closure_call)]
                ($body)(D::c(self), o)
            }
        }
    };
}
binop!(Add, add, |a: D, b: D| {
    let mut d = a.d;
    d.iter_mut().zip(b.d).for_each(|(x, y)| *x += y);
    D { v: a.v + b.v, d }
});
binop!(Sub, sub, |a: D, b: D| {
    let mut d = a.d;
    d.iter_mut().zip(b.d).for_each(|(x, y)| *x -= y);
    D { v: a.v - b.v, d }
});
binop!(Mul, mul, |a: D, b: D| {
    let mut d = [0.0; N];
    for k in 0..N {
        d[k] = a.d[k] * b.v + a.v * b.d[k];
    }
    D { v: a.v * b.v, d }
});
binop!(Div, div, |a: D, b: D| {
    let mut d = [0.0; N];
    let v = a.v / b.v;
    for k in 0..N {
        d[k] = (a.d[k] - v * b.d[k]) / b.v;
    }
    D { v, d }
});
impl std::ops::Neg for D {
    type Output = D;
    fn neg(self) -> D {
        self.chain(-self.v, -1.0)
    }
}

type Model = fn(&[D], &[f64]) -> D;

fn gauss(b: &[D], x: &[f64]) -> D {
    let x = x[0];
    b[0] * (-b[1] * x).exp()
        + b[2] * (-((x - b[3]) * (x - b[3])) / (b[4] * b[4])).exp()
        + b[5] * (-((x - b[6]) * (x - b[6])) / (b[7] * b[7])).exp()
}
fn lanczos(b: &[D], x: &[f64]) -> D {
    let x = x[0];
    b[0] * (-b[1] * x).exp() + b[2] * (-b[3] * x).exp() + b[4] * (-b[5] * x).exp()
}
fn rat3(b: &[D], x: &[f64]) -> D {
    let x = x[0];
    (b[0] + b[1] * x + b[2] * (x * x) + b[3] * (x * x * x)) / (1.0 + b[4] * x + b[5] * (x * x) + b[6] * (x * x * x))
}
fn chwirut(b: &[D], x: &[f64]) -> D {
    (-b[0] * x[0]).exp() / (b[1] + b[2] * x[0])
}
fn exp1(b: &[D], x: &[f64]) -> D {
    b[0] * (1.0 - (-b[1] * x[0]).exp())
}
fn enso(b: &[D], x: &[f64]) -> D {
    let t = 2.0 * std::f64::consts::PI * x[0];
    b[0] + b[1] * (t / 12.0).cos()
        + b[2] * (t / 12.0).sin()
        + b[4] * (t / b[3]).cos()
        + b[5] * (t / b[3]).sin()
        + b[7] * (t / b[6]).cos()
        + b[8] * (t / b[6]).sin()
}

/// The 27 problems in NIST's order of difficulty (lower, average, higher), with their models.
const PROBLEMS: [(&str, Model); 27] = [
    ("Misra1a", exp1),
    ("Chwirut2", chwirut),
    ("Chwirut1", chwirut),
    ("Lanczos3", lanczos),
    ("Gauss1", gauss),
    ("Gauss2", gauss),
    ("DanWood", |b, x| b[0] * D::c(x[0]).pow(b[1])),
    ("Misra1b", |b, x| b[0] * (1.0 - (1.0 + b[1] * x[0] / 2.0).powf(-2.0))),
    ("Kirby2", |b, x| {
        let x = x[0];
        (b[0] + b[1] * x + b[2] * (x * x)) / (1.0 + b[3] * x + b[4] * (x * x))
    }),
    ("Hahn1", rat3),
    ("Nelson", |b, x| b[0] - b[1] * x[0] * (-b[2] * x[1]).exp()),
    ("MGH17", |b, x| b[0] + b[1] * (-b[3] * x[0]).exp() + b[2] * (-b[4] * x[0]).exp()),
    ("Lanczos1", lanczos),
    ("Lanczos2", lanczos),
    ("Gauss3", gauss),
    ("Misra1c", |b, x| b[0] * (1.0 - (1.0 + 2.0 * b[1] * x[0]).powf(-0.5))),
    ("Misra1d", |b, x| b[0] * b[1] * x[0] / (1.0 + b[1] * x[0])),
    ("Roszman1", |b, x| b[0] - b[1] * x[0] - (b[2] / (x[0] - b[3])).atan() / std::f64::consts::PI),
    ("ENSO", enso),
    ("MGH09", |b, x| {
        let x = x[0];
        b[0] * (x * x + b[1] * x) / (x * x + b[2] * x + b[3])
    }),
    ("Thurber", rat3),
    ("BoxBOD", exp1),
    ("Rat42", |b, x| b[0] / (1.0 + (b[1] - b[2] * x[0]).exp())),
    ("MGH10", |b, x| b[0] * (b[1] / (x[0] + b[2])).exp()),
    ("Eckerle4", |b, x| {
        let z = (x[0] - b[2]) / b[1];
        (b[0] / b[1]) * (-0.5 * (z * z)).exp()
    }),
    ("Rat43", |b, x| b[0] / (1.0 + (b[1] - b[2] * x[0]).exp()).pow(1.0 / b[3])),
    ("Bennett5", |b, x| b[0] * (b[1] + x[0]).pow(-1.0 / b[2])),
];

/// (problem, start, digits measured, why): fits that do not reach 6 digits, with the measured figure. The test
/// requires each to stay within 0.5 digit of the figure and its final Jacobian to be reported rank-deficient.
const EXPECTED_FAILURES: &[(&str, usize, f64, &str)] = &[(
    "BoxBOD",
    1,
    -2.32,
    "from b = (1, 1) the first steps push b2 to ~115, where dr/db2 = b1·x·exp(-b2·x) ≤ 1e-47: the model saturates \
     at y = b1, the Jacobian has rank 1 in f64 and the gradient vanishes (a false stationary point, b = (172.5, \
     114.8)). MINPACK (scipy least_squares method=lm, exact Jacobian) stops at the same point: -2.20 digits.",
)];

struct Nist {
    starts: [Vec<f64>; 2],
    certified: Vec<f64>,
    y: Vec<f64>,
    x: Vec<Vec<f64>>,
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn parse(name: &str) -> Nist {
    let text = std::fs::read_to_string(fixtures().join("nist").join(format!("{name}.dat"))).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut i = lines.iter().position(|l| l.contains("Start 1")).unwrap() + 1;
    let (mut s1, mut s2, mut cert) = (vec![], vec![], vec![]);
    while !lines[i].trim().is_empty() {
        let tok: Vec<f64> =
            lines[i].split('=').nth(1).unwrap().split_whitespace().map(|t| t.parse().unwrap()).collect();
        s1.push(tok[0]);
        s2.push(tok[1]);
        cert.push(tok[2]);
        i += 1;
    }
    let d = lines.iter().position(|l| l.starts_with("Data:") && l.split_whitespace().nth(1) == Some("y")).unwrap();
    let (mut y, mut x) = (vec![], vec![]);
    for l in &lines[d + 1..] {
        let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
        if !v.is_empty() {
            y.push(v[0]);
            x.push(v[1..].to_vec());
        }
    }
    Nist { starts: [s1, s2], certified: cert, y, x }
}

struct Fit<'a> {
    model: Model,
    data: &'a Nist,
    log_y: bool,
}

impl Fit<'_> {
    fn eval(&self, b: &[f64], mut each: impl FnMut(usize, D)) {
        let n = b.len();
        let bd: Vec<D> = (0..n).map(|j| D::var(b[j], j)).collect();
        for (i, (x, &y)) in self.data.x.iter().zip(&self.data.y).enumerate() {
            let y = if self.log_y { y.ln() } else { y };
            each(i, (self.model)(&bd, x) - y);
        }
    }
}

impl LeastSquaresProblem for Fit<'_> {
    fn num_residuals(&self) -> usize {
        self.data.y.len()
    }
    fn num_params(&self) -> usize {
        self.data.certified.len()
    }
    fn residuals(&mut self, b: &[f64], r: &mut [f64]) {
        self.eval(b, |i, d| r[i] = d.v);
    }
    fn jacobian(&mut self, b: &[f64], jac: &mut [f64]) -> bool {
        let n = b.len();
        self.eval(b, |i, d| jac[i * n..(i + 1) * n].copy_from_slice(&d.d[..n]));
        true
    }
}

fn digits(got: &[f64], want: &[f64]) -> f64 {
    got.iter()
        .zip(want)
        .map(|(g, w)| {
            let e = (g - w).abs() / w.abs();
            if e == 0.0 { 11.0 } else { (-e.log10()).min(11.0) }
        })
        .fold(f64::INFINITY, f64::min)
}

/// MINPACK's digits and cost per (problem, start), read from the scipy golden (a tiny JSON scan: no serde here).
fn minpack() -> Vec<(String, usize, f64, f64)> {
    let text = std::fs::read_to_string(fixtures().join("scipy_lm/nist_minpack.json")).unwrap();
    let field = |case: &str, key: &str| -> String {
        let k = case.find(&format!("\"{key}\":")).unwrap() + key.len() + 3;
        case[k..].split([',', '\n', '}']).next().unwrap().trim().trim_matches('"').to_string()
    };
    text.split("\"problem\":")
        .skip(1)
        .map(|c| {
            let c = format!("\"problem\":{c}");
            (
                field(&c, "problem"),
                field(&c, "start").parse().unwrap(),
                field(&c, "digits").parse().unwrap(),
                field(&c, "cost").parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn nist_strd_all_54_fits() {
    let lm = LevenbergMarquardt::new(LmParams {
        gradient_tolerance: 1e-15,
        step_tolerance: 1e-15,
        cost_tolerance: 1e-15,
        max_iterations: 20000,
        ..Default::default()
    });
    let reference = minpack();
    let mut table = String::from("problem    start  digits  MINPACK  iterations  evaluations  termination\n");
    let mut failures = vec![];
    let mut cost_failures = vec![];
    for (name, model) in PROBLEMS {
        let data = parse(name);
        for start in 0..2 {
            let mut fit = Fit { model, data: &data, log_y: name == "Nelson" };
            let mut b = data.starts[start].clone();
            let rep = lm.minimize(&mut fit, &mut b).unwrap();
            let d = digits(&b, &data.certified);
            let (_, _, mp_digits, mp_cost) =
                reference.iter().find(|(p, s, _, _)| p == name && *s == start + 1).cloned().unwrap();
            writeln!(
                table,
                "{name:10} {:5}  {d:6.2}  {mp_digits:7.2}  {:10}  {:11}  {:?}",
                start + 1,
                rep.iterations,
                rep.residual_evaluations,
                rep.termination
            )
            .unwrap();
            let expected = EXPECTED_FAILURES.iter().find(|(p, s, _, _)| *p == name && *s == start + 1);
            match (d >= 6.0, expected) {
                (true, None) => {}
                (false, Some(&(_, _, measured, _))) => {
                    if (d - measured).abs() > 0.5 || !rep.rank_deficient(data.certified.len()) {
                        failures.push(format!(
                            "{name} start {}: expected failure changed: {d:.2} digits, {rep:?}",
                            start + 1
                        ));
                    }
                }
                (false, None) => failures.push(format!("{name} start {}: {d:.2} digits, b = {b:?}", start + 1)),
                (true, Some(_)) => {
                    failures.push(format!("{name} start {}: now reaches {d:.2}: update EXPECTED_FAILURES", start + 1))
                }
            }
            // Rounding floor: each residual is computed with an error of about 4ε·|y|, which moves the cost by up
            // to ‖r‖·√m·4ε·max|y| (Lanczos1/2 fit to ~1e-13, where only this floor separates the two solvers).
            let ymax = data.y.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
            let floor = (2.0 * mp_cost).sqrt() * (data.y.len() as f64).sqrt() * 4.0 * f64::EPSILON * ymax;
            if mp_digits >= 6.0 && rep.final_cost > mp_cost * (1.0 + 1e-9) + floor {
                cost_failures.push(format!(
                    "{name} start {}: cost {:e} > MINPACK's {mp_cost:e}",
                    start + 1,
                    rep.final_cost
                ));
            }
        }
    }
    println!("{table}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(cost_failures.is_empty(), "{}", cost_failures.join("\n"));
}
