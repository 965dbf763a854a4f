//! Parameters that are constants or schedules `scale * k^power`, `k = t + 1`.

use serde::{Deserialize, Serialize};

/// A step-size-like parameter: `scale * (t + 1)^power` at iteration `t`.
///
/// A constant is `power = 0`. The paper's CP-SGD-T row is
/// `gamma = 45 k`, `omega = 5 k`, `eta = 1e-4 / k`; Theorem 1's
/// `gamma = beta1 * omega`, `eta = beta2 / omega` is two schedules with the
/// same power (or constants).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// Multiplier.
    pub scale: f64,
    /// Exponent of `k = t + 1`.
    #[serde(default)]
    pub power: f64,
}

impl Schedule {
    /// A constant parameter.
    pub const fn constant(value: f64) -> Self {
        Self {
            scale: value,
            power: 0.0,
        }
    }

    /// The value at iteration `t` (round `t` to round `t + 1`).
    #[inline]
    pub fn at(&self, t: u64) -> f64 {
        if self.power == 0.0 {
            self.scale
        } else {
            self.scale * ((t + 1) as f64).powf(self.power)
        }
    }

    /// Whether the parameter is the same at every iteration.
    pub fn is_constant(&self) -> bool {
        self.power == 0.0
    }
}

impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_constant() {
            write!(f, "{}", self.scale)
        } else if self.power == 1.0 {
            write!(f, "{} k", self.scale)
        } else if self.power == -1.0 {
            write!(f, "{} / k", self.scale)
        } else {
            write!(f, "{} k^{}", self.scale, self.power)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_time_varying_row() {
        let gamma = Schedule {
            scale: 45.0,
            power: 1.0,
        };
        let eta = Schedule {
            scale: 1e-4,
            power: -1.0,
        };
        assert_eq!(gamma.at(0), 45.0);
        assert_eq!(gamma.at(9), 450.0);
        assert!((eta.at(9) - 1e-5).abs() < 1e-20);
        // the product eta * gamma stays constant
        assert!((eta.at(99) * gamma.at(99) - 45e-4).abs() < 1e-15);
    }
}
