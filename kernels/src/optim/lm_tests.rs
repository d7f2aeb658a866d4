use super::*;
use crate::optim::{LeastSquaresProblem, Loss};

/// Rosenbrock as least squares: r = (10(x₁ − x₀²), 1 − x₀); minimum (1, 1), cost 0.
struct Rosenbrock;
impl LeastSquaresProblem for Rosenbrock {
    fn num_residuals(&self) -> usize {
        2
    }
    fn num_params(&self) -> usize {
        2
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64]) {
        r[0] = 10.0 * (x[1] - x[0] * x[0]);
        r[1] = 1.0 - x[0];
    }
    fn jacobian(&mut self, x: &[f64], j: &mut [f64]) -> bool {
        j.copy_from_slice(&[-20.0 * x[0], 10.0, -1.0, 0.0]);
        true
    }
}

/// y = a·exp(b·t) + outliers; no analytic Jacobian.
struct ExpFit {
    t: Vec<f64>,
    y: Vec<f64>,
}
impl ExpFit {
    fn new(outliers: bool) -> Self {
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
        let mut y: Vec<f64> = t.iter().map(|&t| 3.0 * (-0.7 * t).exp()).collect();
        if outliers {
            for i in (0..40).step_by(7) {
                y[i] += 5.0;
            }
        }
        Self { t, y }
    }
}
impl LeastSquaresProblem for ExpFit {
    fn num_residuals(&self) -> usize {
        self.t.len()
    }
    fn num_params(&self) -> usize {
        2
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64]) {
        for i in 0..self.t.len() {
            r[i] = x[0] * (x[1] * self.t[i]).exp() - self.y[i];
        }
    }
}

fn solve<P: LeastSquaresProblem>(p: &mut P, x: &mut [f64], params: LmParams) -> LmReport {
    LevenbergMarquardt::new(params).minimize(p, x).unwrap()
}

#[test]
fn rosenbrock_analytic_converges() {
    // Zero-residual problem: expect the exact minimum to ~1e-10 (the iteration stops on the gradient or step).
    let mut x = [-1.2, 1.0];
    let rep = solve(&mut Rosenbrock, &mut x, LmParams::default());
    assert!((x[0] - 1.0).abs() < 1e-10 && (x[1] - 1.0).abs() < 1e-10, "{x:?} {rep:?}");
    assert!(rep.final_cost < 1e-20 && rep.jacobian_rank == 2, "{rep:?}");
    assert!(rep.iterations < 100);
}

#[test]
fn numeric_jacobians_fit_exact_data() {
    // Exact data: forward differences reach ~1e-7 relative (the Jacobian error is √ε; the minimum itself is
    // exact because the residual vanishes there), central differences as well or better.
    for mode in [JacobianMode::Forward, JacobianMode::Central] {
        let mut x = [1.0, 0.0];
        let rep = solve(&mut ExpFit::new(false), &mut x, LmParams { jacobian: mode, ..Default::default() });
        assert!((x[0] - 3.0).abs() < 1e-7 && (x[1] + 0.7).abs() < 1e-7, "{mode:?} {x:?} {rep:?}");
        assert!(rep.residual_evaluations > rep.iterations * if mode == JacobianMode::Central { 4 } else { 2 });
    }
}

#[test]
fn robust_losses_resist_outliers() {
    // 6 of 40 points carry +5 outliers: plain LS is pulled far off (> 0.1 on a), Huber/Cauchy stay close.
    // Bounds: plain error measured 0.9; Cauchy with c = 0.1 lands within 1e-3 (outlier weight ~4e-4), Huber with
    // c = 0.1 within 0.05 (outliers still count linearly).
    let params = LmParams { jacobian: JacobianMode::Central, max_iterations: 500, ..Default::default() };
    let mut x = [1.0, 0.0];
    solve(&mut ExpFit::new(true), &mut x, params);
    assert!((x[0] - 3.0).abs() > 0.1, "{x:?}");
    let mut x = [1.0, 0.0];
    solve(&mut ExpFit::new(true), &mut x, LmParams { loss: Loss::Cauchy(0.1), ..params });
    assert!((x[0] - 3.0).abs() < 1e-3 && (x[1] + 0.7).abs() < 1e-3, "cauchy {x:?}");
    let mut x = [1.0, 0.0];
    solve(&mut ExpFit::new(true), &mut x, LmParams { loss: Loss::Huber(0.1), ..params });
    assert!((x[0] - 3.0).abs() < 0.05 && (x[1] + 0.7).abs() < 0.05, "huber {x:?}");
}

/// r = (x₀ + x₁ − 3, 2(x₀ + x₁) − 6, …): only x₀ + x₁ is determined.
struct RankDeficient;
impl LeastSquaresProblem for RankDeficient {
    fn num_residuals(&self) -> usize {
        3
    }
    fn num_params(&self) -> usize {
        2
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64]) {
        let s = x[0] + x[1];
        r[0] = s - 3.0;
        r[1] = 2.0 * s - 6.1;
        r[2] = -s + 2.9;
    }
    fn jacobian(&mut self, _x: &[f64], j: &mut [f64]) -> bool {
        j.copy_from_slice(&[1.0, 1.0, 2.0, 2.0, -1.0, -1.0]);
        true
    }
}

#[test]
fn rank_deficiency_is_reported() {
    let mut x = [0.0, 0.0];
    let rep = solve(&mut RankDeficient, &mut x, LmParams::default());
    assert_eq!(rep.jacobian_rank, 1, "{rep:?}");
    assert!(rep.rank_deficient(2));
    // The determined combination still reaches its LS value (3 + 2·6.1 + 2.9)/6 = 3.01666…
    assert!((x[0] + x[1] - 18.1 / 6.0).abs() < 1e-9, "{x:?}");
}

/// r = sqrt(x) − 2 with a start far enough that full steps go negative (NaN): those must be rejected.
struct SqrtProblem;
impl LeastSquaresProblem for SqrtProblem {
    fn num_residuals(&self) -> usize {
        1
    }
    fn num_params(&self) -> usize {
        1
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64]) {
        r[0] = x[0].sqrt() - 2.0;
    }
    fn jacobian(&mut self, x: &[f64], j: &mut [f64]) -> bool {
        j[0] = 0.5 / x[0].sqrt();
        true
    }
}

#[test]
fn non_finite_trials_are_rejected() {
    let mut x = [100.0];
    let rep = solve(&mut SqrtProblem, &mut x, LmParams { initial_damping: 1e-12, ..Default::default() });
    assert!((x[0] - 4.0).abs() < 1e-8, "{x:?} {rep:?}");
}

#[test]
fn bad_input_is_an_error() {
    let lm = LevenbergMarquardt::default();
    assert!(lm.minimize(&mut Rosenbrock, &mut [1.0]).is_err());
    assert!(lm.minimize(&mut Rosenbrock, &mut [f64::NAN, 1.0]).is_err());
    assert!(lm.minimize(&mut ExpFit::new(false), &mut [1.0, 0.0]).is_err(), "analytic requested, none given");
    assert!(lm.minimize(&mut SqrtProblem, &mut [-1.0]).is_err(), "NaN start cost");
    for params in [
        LmParams { gradient_tolerance: -1.0, ..Default::default() },
        LmParams { step_tolerance: f64::NAN, ..Default::default() },
        LmParams { initial_damping: 0.0, ..Default::default() },
        LmParams { loss: Loss::Huber(0.0), ..Default::default() },
    ] {
        assert!(LevenbergMarquardt::new(params).minimize(&mut Rosenbrock, &mut [0.0, 0.0]).is_err(), "{params:?}");
    }
    /// m < n.
    struct Under;
    impl LeastSquaresProblem for Under {
        fn num_residuals(&self) -> usize {
            1
        }
        fn num_params(&self) -> usize {
            2
        }
        fn residuals(&mut self, _x: &[f64], r: &mut [f64]) {
            r[0] = 0.0;
        }
    }
    assert!(lm.minimize(&mut Under, &mut [0.0, 0.0]).is_err());
}

#[test]
fn iteration_limit_is_reported() {
    let mut x = [-1.2, 1.0];
    let rep = solve(&mut Rosenbrock, &mut x, LmParams { max_iterations: 2, ..Default::default() });
    assert_eq!(rep.termination, Termination::MaxIterations);
    assert_eq!(rep.iterations, 2);
    assert!(rep.final_cost < rep.initial_cost);
}
