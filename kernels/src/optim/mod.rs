//! Dense nonlinear least squares: Levenberg-Marquardt on faer.
//!
//! ```text
//! minimise  C(x) = ½ Σᵢ ρ(rᵢ(x)²)        (ρ(s) = s without a robust loss)
//!
//! r = residuals(x); C = cost(r)
//! λ = initial_damping; ν = 2; D = 0
//! loop (one Jacobian per iteration):
//!     J = jacobian(x)                       analytic, or forward / central differences
//!     w = sqrt(ρ'(rᵢ²)) per row; r̃ = w·r; J̃ = w·J              (IRLS weights; 1 without a loss)
//!     [J̃ | r̃] = Q·[R | q]                  one Householder QR of the m×(n+1) matrix (faer)
//!     D_j = max(D_j, ‖J̃_j‖)                 Marquardt scaling, MINPACK's mode 1 (0 columns get 1)
//!     if max_j |(J̃ᵀr̃)_j| / (D_j ‖r̃‖) ≤ gtol: stop (gradient)
//!     repeat:
//!         [R | q ; √λ·D | 0] = Q'·[R' | q']   QR of the small 2n×(n+1) matrix
//!         δ = −R'⁻¹ q'                      solves (J̃ᵀJ̃ + λD²) δ = −J̃ᵀr̃ without forming J̃ᵀJ̃
//!         pred = ½‖Rδ‖² + λ‖Dδ‖²            predicted decrease (a sum of positive terms: no cancellation)
//!         ρ_gain = (C(x) − C(x+δ)) / pred
//!         if ρ_gain > 0: x += δ; λ *= max(⅓, 1 − (2ρ_gain − 1)³); ν = 2         (Nielsen's update)
//!         else:          λ *= ν; ν *= 2
//!         if ‖Dδ‖ ≤ xtol·(‖Dx‖ + xtol): stop (step)
//!         if accepted and actual and predicted decrease ≤ ftol·C: stop (cost)
//!     until accepted
//!     if iterations == max_iterations: stop
//! ```
//!
//! **Trust-region rule.** The damping follows Nielsen's rule (H. B. Nielsen, *Damping parameter in Marquardt's
//! method*, IMM-REP-1999-05), not MINPACK's: λ shrinks smoothly with the gain ratio and grows geometrically (×2, ×4,
//! ×8...) after consecutive rejections. The scaling `D` is MINPACK's (column norms, never decreasing), so the solver
//! is invariant to a diagonal rescaling of the parameters, as `scipy.optimize.least_squares(method="lm")` is.
//!
//! **Linear algebra.** Each iteration does one QR of `[J̃ | r̃]` (m×(n+1)) and each trial step one QR of the
//! (2n)×(n+1) matrix stacking `R` on `√λ·D`, so the normal matrix `JᵀJ` (whose condition number is the square of
//! `J`'s) is never formed: this is what lets the hard NIST problems (MGH09, MGH10, Bennett5, Eckerle4...) reach 6+
//! significant digits. Every buffer (residuals, Jacobian, QR storage and faer's scratch) is allocated once at the
//! start of [`LevenbergMarquardt::minimize`]; iterations allocate nothing.
//!
//! **Robust losses.** [`Loss::Huber`] and [`Loss::Cauchy`] reweight rows by `sqrt(ρ'(r²))` each iteration
//! (iteratively reweighted least squares, without the second-order "Triggs" correction); the gain ratio uses the
//! true robust cost, so accepted steps always decrease it. `ρ` is scaled like scipy's `f_scale = c`:
//! `ρ(s) = c²·ρ₀(s/c²)`.
//!
//! **Tolerance.** No OpenCV function is matched here. Tests: the 27 NIST StRD problems from both certified starts
//! (≥ 6 significant digits of the certified parameters, `tests/nist.rs`) and scipy's MINPACK wrapper on a few
//! problems (`tests/nist.rs`, goldens from `fixtures/lm_cases.py`).
//!
//! ```
//! use peregrine_kernels::optim::{LeastSquaresProblem, LevenbergMarquardt, LmParams};
//! // Fit y = a·exp(b·t) to exact data made with a = 2, b = -0.5.
//! struct Exp { t: Vec<f64>, y: Vec<f64> }
//! impl LeastSquaresProblem for Exp {
//!     fn num_residuals(&self) -> usize { self.t.len() }
//!     fn num_params(&self) -> usize { 2 }
//!     fn residuals(&mut self, x: &[f64], r: &mut [f64]) {
//!         for i in 0..self.t.len() { r[i] = x[0] * (x[1] * self.t[i]).exp() - self.y[i]; }
//!     }
//! }
//! let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.3).collect();
//! let y = t.iter().map(|&t| 2.0 * (-0.5 * t).exp()).collect();
//! let mut x = [1.0, 0.0];
//! let params = LmParams { jacobian: peregrine_kernels::optim::JacobianMode::Central, ..Default::default() };
//! let report = LevenbergMarquardt::new(params).minimize(&mut Exp { t, y }, &mut x)?;
//! assert!((x[0] - 2.0).abs() < 1e-7 && (x[1] + 0.5).abs() < 1e-7, "{x:?} {report:?}");
//! # Ok::<(), peregrine_kernels::Error>(())
//! ```

mod lm;
mod loss;

pub use lm::LevenbergMarquardt;
pub use loss::Loss;

/// A least-squares problem: `m` residuals of `n` parameters, and optionally their Jacobian.
pub trait LeastSquaresProblem {
    /// Number of residuals `m` (must be ≥ the number of parameters).
    fn num_residuals(&self) -> usize;
    /// Number of parameters `n` (≥ 1).
    fn num_params(&self) -> usize;
    /// Writes the `m` residuals at `x` into `r`. Non-finite values are allowed: a trial step that produces them is
    /// rejected (and at the start point they are an error).
    fn residuals(&mut self, x: &[f64], r: &mut [f64]);
    /// Writes the Jacobian `∂rᵢ/∂xⱼ` at `x` into `jac`, row-major `m×n` (`jac[i * n + j]`), and returns `true`; or
    /// returns `false` (the default) when the problem has no analytic Jacobian. Only called with
    /// [`JacobianMode::Analytic`].
    fn jacobian(&mut self, x: &[f64], jac: &mut [f64]) -> bool {
        let _ = (x, jac);
        false
    }
}

/// How the Jacobian is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum JacobianMode {
    /// [`LeastSquaresProblem::jacobian`] (it must return `true`).
    #[default]
    Analytic,
    /// Forward differences, step `√ε·max(|xⱼ|, 1)`: `n` extra residual evaluations per iteration.
    Forward,
    /// Central differences, step `ε^⅓·max(|xⱼ|, 1)`: `2n` extra residual evaluations per iteration.
    Central,
}

/// Parameters of [`LevenbergMarquardt`]. The tolerance defaults are those of `scipy.optimize.least_squares`
/// (`ftol = xtol = gtol = 1e-8`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmParams {
    /// Jacobian source. Default: analytic.
    pub jacobian: JacobianMode,
    /// Stop when `max_j |(Jᵀr)_j| / (D_j‖r‖) ≤ gradient_tolerance` (cosine between `r` and a scaled column).
    /// Default `1e-8`.
    pub gradient_tolerance: f64,
    /// Stop when the scaled step `‖Dδ‖ ≤ step_tolerance·(‖Dx‖ + step_tolerance)`. Default `1e-8`.
    pub step_tolerance: f64,
    /// Stop when an accepted step decreases the cost, and was predicted to, by at most
    /// `cost_tolerance·cost`. Default `1e-8`.
    pub cost_tolerance: f64,
    /// Maximum number of iterations (Jacobian evaluations); 0 (the default) means `100·(n + 1)`, MINPACK's
    /// `maxfev` scale.
    pub max_iterations: usize,
    /// Initial damping λ₀ relative to the scaling (`D² = diag(JᵀJ)` at the start, so `λ₀·D²` is Nielsen's
    /// `τ·max diag(JᵀJ)`-like start per column). Default `1e-3`.
    pub initial_damping: f64,
    /// Robust loss. Default [`Loss::Linear`] (plain least squares).
    pub loss: Loss,
}

impl Default for LmParams {
    fn default() -> Self {
        Self {
            jacobian: JacobianMode::Analytic,
            gradient_tolerance: 1e-8,
            step_tolerance: 1e-8,
            cost_tolerance: 1e-8,
            max_iterations: 0,
            initial_damping: 1e-3,
            loss: Loss::Linear,
        }
    }
}

/// Why [`LevenbergMarquardt::minimize`] stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The scaled gradient fell below `gradient_tolerance` (includes an exactly zero residual).
    Gradient,
    /// The scaled step fell below `step_tolerance`.
    Step,
    /// The relative cost decrease fell below `cost_tolerance`.
    Cost,
    /// `max_iterations` reached.
    MaxIterations,
    /// The damping grew past `1e300` without finding a decreasing step (no progress is possible in f64).
    DampingOverflow,
    /// The Jacobian held a NaN or infinity; `x` is the last point with a finite cost.
    NonFiniteJacobian,
}

/// What [`LevenbergMarquardt::minimize`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct LmReport {
    /// Why it stopped.
    pub termination: Termination,
    /// Iterations (= Jacobian evaluations).
    pub iterations: usize,
    /// Residual evaluations, including those of numeric Jacobians.
    pub residual_evaluations: usize,
    /// Cost `½ Σ ρ(rᵢ²)` at the start point.
    pub initial_cost: f64,
    /// Cost at the returned point.
    pub final_cost: f64,
    /// Numerical rank of the (weighted) Jacobian at the returned point: singular values above
    /// `σ_max·max(m, n)·ε`.
    pub jacobian_rank: usize,
}

impl LmReport {
    /// `true` when the final Jacobian has rank below the number of parameters: the minimum is not unique (some
    /// parameter combination is undetermined) and the returned parameters along it are arbitrary.
    pub fn rank_deficient(&self, num_params: usize) -> bool {
        self.jacobian_rank < num_params
    }
}
