//! Robust losses `ρ(s)` of the squared residual `s = r²`, scaled by `c` as scipy's `f_scale`:
//! `ρ(s) = c²·ρ₀(s / c²)`.
//!
//! ```text
//! Linear:  ρ(s) = s                                   ρ'(s) = 1
//! Huber:   ρ(s) = s            if s ≤ c²               ρ'(s) = 1
//!               = 2c√s − c²    otherwise               ρ'(s) = c/√s
//! Cauchy:  ρ(s) = c²·ln(1 + s/c²)                      ρ'(s) = 1 / (1 + s/c²)
//! ```

use crate::{Error, Result};

/// A robust loss applied to each squared residual (see the module doc of [`crate::optim`]).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Loss {
    /// Plain least squares, `ρ(s) = s`.
    #[default]
    Linear,
    /// Huber's loss with threshold `c` (residuals beyond `c` count linearly).
    Huber(f64),
    /// Cauchy (Lorentzian) loss with scale `c`.
    Cauchy(f64),
}

impl Loss {
    /// Checks the scale: finite and > 0.
    pub(crate) fn validate(self) -> Result<()> {
        match self {
            Loss::Linear => Ok(()),
            Loss::Huber(c) | Loss::Cauchy(c) => {
                if c.is_finite() && c > 0.0 {
                    Ok(())
                } else {
                    Err(Error::invalid("levenberg_marquardt", "loss scale", c, "must be finite and > 0"))
                }
            }
        }
    }

    /// `ρ(s)`.
    pub fn rho(self, s: f64) -> f64 {
        match self {
            Loss::Linear => s,
            Loss::Huber(c) => {
                if s <= c * c {
                    s
                } else {
                    2.0 * c * s.sqrt() - c * c
                }
            }
            Loss::Cauchy(c) => c * c * (s / (c * c)).ln_1p(),
        }
    }

    /// `ρ'(s)`, the weight of a row in the reweighted problem.
    pub fn weight(self, s: f64) -> f64 {
        match self {
            Loss::Linear => 1.0,
            Loss::Huber(c) => {
                if s <= c * c {
                    1.0
                } else {
                    c / s.sqrt()
                }
            }
            Loss::Cauchy(c) => 1.0 / (1.0 + s / (c * c)),
        }
    }

    /// `½ Σ ρ(rᵢ²)`.
    pub fn cost(self, r: &[f64]) -> f64 {
        match self {
            Loss::Linear => 0.5 * r.iter().map(|v| v * v).sum::<f64>(),
            _ => 0.5 * r.iter().map(|v| self.rho(v * v)).sum::<f64>(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_is_the_derivative_of_rho() {
        // Central difference of ρ at a few s, tolerance 1e-6 relative (difference error ~h² with h = 1e-4·s).
        for loss in [Loss::Linear, Loss::Huber(1.5), Loss::Cauchy(0.7)] {
            for s in [0.01, 0.5, 1.0, 4.0, 100.0] {
                let h = 1e-4 * s;
                let d = (loss.rho(s + h) - loss.rho(s - h)) / (2.0 * h);
                assert!(
                    (d - loss.weight(s)).abs() <= 1e-6 * d.abs().max(1e-3),
                    "{loss:?} s={s}: {d} vs {}",
                    loss.weight(s)
                );
            }
        }
    }

    #[test]
    fn bad_scale_is_an_error() {
        assert!(Loss::Huber(0.0).validate().is_err());
        assert!(Loss::Cauchy(f64::NAN).validate().is_err());
        assert!(Loss::Huber(-1.0).validate().is_err());
        assert!(Loss::Cauchy(2.0).validate().is_ok());
    }
}
