//! The Levenberg-Marquardt iteration (see the module doc of [`crate::optim`] for the algorithm).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::qr::no_pivoting::factor::{qr_in_place, qr_in_place_scratch, recommended_block_size};
use faer::linalg::triangular_solve::solve_upper_triangular_in_place;
use faer::{Mat, Par};

use super::{JacobianMode, LeastSquaresProblem, LmParams, LmReport, Loss, Termination};
use crate::{Error, Result};

const WHAT: &str = "levenberg_marquardt";

/// A Levenberg-Marquardt solver with fixed [`LmParams`].
#[derive(Clone, Debug, Default)]
pub struct LevenbergMarquardt {
    /// The parameters used by [`LevenbergMarquardt::minimize`].
    pub params: LmParams,
}

/// Every buffer the iteration needs, allocated once per call.
struct Work {
    m: usize,
    n: usize,
    r: Vec<f64>,
    r_trial: Vec<f64>,
    r_minus: Vec<f64>,
    jac: Vec<f64>,
    weight: Vec<f64>,
    x_trial: Vec<f64>,
    diag: Vec<f64>,
    aug: Mat<f64>,
    aug_coeff: Mat<f64>,
    small: Mat<f64>,
    small_coeff: Mat<f64>,
    delta: Mat<f64>,
    mem: MemBuffer,
    evaluations: usize,
}

impl LevenbergMarquardt {
    /// A solver with these parameters.
    pub fn new(params: LmParams) -> Self {
        Self { params }
    }

    /// Minimises `½ Σ ρ(rᵢ(x)²)` starting from `x`, which holds the result on return (also when the report says
    /// the iteration limit was reached).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `n = 0`, `m < n`, `x.len() ≠ n`, a negative or non-finite tolerance, a
    /// non-positive initial damping, a bad loss scale, or [`JacobianMode::Analytic`] on a problem without an
    /// analytic Jacobian; [`Error::NonFinite`] for a non-finite start point or start cost.
    pub fn minimize<P: LeastSquaresProblem + ?Sized>(&self, problem: &mut P, x: &mut [f64]) -> Result<LmReport> {
        let p = &self.params;
        let (m, n) = (problem.num_residuals(), problem.num_params());
        if n == 0 {
            return Err(Error::invalid(WHAT, "num_params", n, "must be at least 1"));
        }
        if m < n {
            return Err(Error::invalid(WHAT, "num_residuals", m, "must be at least the number of parameters"));
        }
        if x.len() != n {
            return Err(Error::invalid(WHAT, "x.len()", x.len(), "must equal num_params"));
        }
        for (name, v) in [
            ("gradient_tolerance", p.gradient_tolerance),
            ("step_tolerance", p.step_tolerance),
            ("cost_tolerance", p.cost_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(WHAT, name, v, "must be finite and >= 0"));
            }
        }
        if !(p.initial_damping.is_finite() && p.initial_damping > 0.0) {
            return Err(Error::invalid(WHAT, "initial_damping", p.initial_damping, "must be finite and > 0"));
        }
        p.loss.validate()?;
        for (j, &v) in x.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite { what: WHAT, name: format!("x[{j}]"), value: v });
            }
        }
        let max_iterations = if p.max_iterations == 0 { 100 * (n + 1) } else { p.max_iterations };

        let mut w = Work::new(m, n);
        problem.residuals(x, &mut w.r);
        w.evaluations += 1;
        let mut cost = p.loss.cost(&w.r);
        if !cost.is_finite() {
            return Err(Error::NonFinite { what: WHAT, name: "cost at the start point".into(), value: cost });
        }
        let initial_cost = cost;
        let mut lambda = p.initial_damping;
        let mut nu = 2.0;
        let mut iterations = 0;
        // `jac_fresh`: the QR in `w.aug` is of the Jacobian at the current `x` (needed for the final rank).
        let mut jac_fresh;
        let termination = 'outer: loop {
            if iterations >= max_iterations {
                jac_fresh = false;
                break Termination::MaxIterations;
            }
            iterations += 1;
            if !w.jacobian(problem, x, p.jacobian)? {
                jac_fresh = false;
                break Termination::NonFiniteJacobian;
            }
            jac_fresh = true;
            w.factor_weighted(p.loss);
            // Marquardt scaling from the column norms of the weighted Jacobian (MINPACK mode 1) and the gradient
            // test, both read off R and q = Qᵀr̃: ‖J̃_j‖ = ‖R_{·j}‖ and J̃ᵀr̃ = Rᵀq.
            let rnorm = norm((0..m).map(|i| w.r[i] * w.weight[i]));
            let mut gmax: f64 = 0.0;
            for j in 0..n {
                let cnorm = norm((0..=j).map(|i| w.aug[(i, j)]));
                let g: f64 = (0..=j).map(|i| w.aug[(i, j)] * w.aug[(i, n)]).sum();
                if cnorm > 0.0 && rnorm > 0.0 {
                    gmax = gmax.max(g.abs() / (cnorm * rnorm));
                }
                let d = if cnorm > 0.0 { cnorm } else { 1.0 };
                w.diag[j] = if iterations == 1 { d } else { w.diag[j].max(d) };
            }
            if rnorm == 0.0 || gmax <= p.gradient_tolerance {
                break Termination::Gradient;
            }
            loop {
                w.damped_step(lambda);
                let step_ok = (0..n).all(|j| w.delta[(j, 0)].is_finite());
                let dx_norm = norm((0..n).map(|j| w.diag[j] * w.delta[(j, 0)]));
                let x_norm = norm((0..n).map(|j| w.diag[j] * x[j]));
                let mut accepted = false;
                let mut small_change = false;
                if step_ok {
                    for j in 0..n {
                        w.x_trial[j] = x[j] + w.delta[(j, 0)];
                    }
                    problem.residuals(&w.x_trial, &mut w.r_trial);
                    w.evaluations += 1;
                    let trial_cost = p.loss.cost(&w.r_trial);
                    // Predicted decrease of the (reweighted) quadratic model: ½‖Rδ‖² + λ‖Dδ‖².
                    let r_delta = norm((0..n).map(|i| (i..n).map(|j| w.aug[(i, j)] * w.delta[(j, 0)]).sum::<f64>()));
                    let pred = 0.5 * r_delta * r_delta + lambda * dx_norm * dx_norm;
                    let actual = cost - trial_cost;
                    let gain = if trial_cost.is_finite() && pred > 0.0 { actual / pred } else { -1.0 };
                    if gain > 0.0 {
                        accepted = true;
                        small_change = actual <= p.cost_tolerance * cost && pred <= p.cost_tolerance * cost;
                        x.copy_from_slice(&w.x_trial);
                        std::mem::swap(&mut w.r, &mut w.r_trial);
                        cost = trial_cost;
                        let t = 2.0 * gain - 1.0;
                        lambda *= (1.0 - t * t * t).max(1.0 / 3.0);
                        lambda = lambda.max(f64::MIN_POSITIVE);
                        nu = 2.0;
                        jac_fresh = false;
                    }
                }
                if !accepted {
                    lambda *= nu;
                    nu *= 2.0;
                    if lambda > 1e300 || !nu.is_finite() {
                        break 'outer Termination::DampingOverflow;
                    }
                }
                if small_change {
                    break 'outer Termination::Cost;
                }
                if step_ok && dx_norm <= p.step_tolerance * (x_norm + p.step_tolerance) {
                    break 'outer Termination::Step;
                }
                if accepted {
                    break;
                }
            }
        };
        if !jac_fresh && termination != Termination::NonFiniteJacobian && w.jacobian(problem, x, p.jacobian)? {
            w.factor_weighted(p.loss);
            jac_fresh = true;
        }
        let jacobian_rank = if jac_fresh { w.rank() } else { 0 };
        Ok(LmReport {
            termination,
            iterations,
            residual_evaluations: w.evaluations,
            initial_cost,
            final_cost: cost,
            jacobian_rank,
        })
    }
}

fn norm(v: impl Iterator<Item = f64>) -> f64 {
    // Scaled to avoid overflow for huge residuals (e.g. bad NIST starts): ‖v‖ = s·‖v/s‖ with s = max|vᵢ|.
    let mut scale = 0.0f64;
    let mut ssq = 1.0f64;
    for x in v {
        if x != 0.0 {
            let a = x.abs();
            if scale < a {
                ssq = 1.0 + ssq * (scale / a) * (scale / a);
                scale = a;
            } else {
                ssq += (a / scale) * (a / scale);
            }
        }
    }
    scale * ssq.sqrt()
}

impl Work {
    fn new(m: usize, n: usize) -> Self {
        let bs = recommended_block_size::<f64>(m, n + 1);
        let bs_small = recommended_block_size::<f64>(2 * n, n + 1);
        let req = StackReq::any_of(&[
            qr_in_place_scratch::<f64>(m, n + 1, bs, Par::Seq, Default::default()),
            qr_in_place_scratch::<f64>(2 * n, n + 1, bs_small, Par::Seq, Default::default()),
        ]);
        Self {
            m,
            n,
            r: vec![0.0; m],
            r_trial: vec![0.0; m],
            r_minus: vec![0.0; m],
            jac: vec![0.0; m * n],
            weight: vec![1.0; m],
            x_trial: vec![0.0; n],
            diag: vec![1.0; n],
            aug: Mat::zeros(m, n + 1),
            aug_coeff: Mat::zeros(bs, m.min(n + 1)),
            small: Mat::zeros(2 * n, n + 1),
            small_coeff: Mat::zeros(bs_small, n + 1),
            delta: Mat::zeros(n, 1),
            mem: MemBuffer::new(req),
            evaluations: 0,
        }
    }

    /// Fills `self.jac` at `x`; `false` when it holds a non-finite value.
    fn jacobian<P: LeastSquaresProblem + ?Sized>(
        &mut self,
        problem: &mut P,
        x: &mut [f64],
        mode: JacobianMode,
    ) -> Result<bool> {
        let (m, n) = (self.m, self.n);
        match mode {
            JacobianMode::Analytic => {
                if !problem.jacobian(x, &mut self.jac) {
                    return Err(Error::invalid(
                        WHAT,
                        "jacobian",
                        "Analytic",
                        "the problem has no analytic Jacobian: use JacobianMode::Forward or Central",
                    ));
                }
            }
            JacobianMode::Forward | JacobianMode::Central => {
                let central = mode == JacobianMode::Central;
                let rel = if central { f64::EPSILON.cbrt() } else { f64::EPSILON.sqrt() };
                self.x_trial.copy_from_slice(x);
                for j in 0..n {
                    let xj = x[j];
                    // The step actually taken (representable): h = (x + h) − x.
                    let h = (xj + rel * xj.abs().max(1.0)) - xj;
                    self.x_trial[j] = xj + h;
                    problem.residuals(&self.x_trial, &mut self.r_trial);
                    self.evaluations += 1;
                    if central {
                        self.x_trial[j] = xj - h;
                        problem.residuals(&self.x_trial, &mut self.r_minus);
                        self.evaluations += 1;
                        for i in 0..m {
                            self.jac[i * n + j] = (self.r_trial[i] - self.r_minus[i]) / (2.0 * h);
                        }
                    } else {
                        for i in 0..m {
                            self.jac[i * n + j] = (self.r_trial[i] - self.r[i]) / h;
                        }
                    }
                    self.x_trial[j] = xj;
                }
            }
        }
        Ok(self.jac.iter().all(|v| v.is_finite()))
    }

    /// Robust weights, then the QR of `[J̃ | r̃]` in place in `self.aug` (R in the upper triangle, `q` in column n).
    fn factor_weighted(&mut self, loss: Loss) {
        let (m, n) = (self.m, self.n);
        for i in 0..m {
            self.weight[i] = if loss == Loss::Linear { 1.0 } else { loss.weight(self.r[i] * self.r[i]).sqrt() };
        }
        for j in 0..n {
            for i in 0..m {
                self.aug[(i, j)] = self.jac[i * n + j] * self.weight[i];
            }
        }
        for i in 0..m {
            self.aug[(i, n)] = self.r[i] * self.weight[i];
        }
        let stack = MemStack::new(&mut self.mem);
        qr_in_place(self.aug.as_mut(), self.aug_coeff.as_mut(), Par::Seq, stack, Default::default());
    }

    /// Solves `(J̃ᵀJ̃ + λD²) δ = −J̃ᵀr̃` through the QR of `[R | q ; √λ·D | 0]`; δ lands in `self.delta`.
    fn damped_step(&mut self, lambda: f64) {
        let n = self.n;
        let s = lambda.sqrt();
        for j in 0..=n {
            for i in 0..n {
                self.small[(i, j)] = if i <= j { self.aug[(i, j)] } else { 0.0 };
                self.small[(n + i, j)] = if i == j { s * self.diag[j] } else { 0.0 };
            }
        }
        let stack = MemStack::new(&mut self.mem);
        qr_in_place(self.small.as_mut(), self.small_coeff.as_mut(), Par::Seq, stack, Default::default());
        for i in 0..n {
            self.delta[(i, 0)] = -self.small[(i, n)];
        }
        solve_upper_triangular_in_place(self.small.as_ref().get(..n, ..n), self.delta.as_mut(), Par::Seq);
    }

    /// Numerical rank of R (= of the weighted Jacobian): singular values above `σ_max·max(m, n)·ε`.
    fn rank(&self) -> usize {
        let n = self.n;
        let r = Mat::from_fn(n, n, |i, j| if i <= j { self.aug[(i, j)] } else { 0.0 });
        match r.singular_values() {
            Ok(sv) => {
                let smax = sv.iter().cloned().fold(0.0, f64::max);
                let tol = smax * (self.m.max(n) as f64) * f64::EPSILON;
                sv.iter().filter(|&&s| s > tol).count()
            }
            Err(_) => 0,
        }
    }
}

#[cfg(test)]
#[path = "lm_tests.rs"]
mod tests;
