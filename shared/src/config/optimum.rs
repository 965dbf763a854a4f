//! The keys of `[problem]` that steer the optimum `x*`: `optimum =
//! { tolerance, starts }` for the search, or `x_star_file` for an `x*`
//! given instead.

use super::resolve::{positive, read};
use super::{ConfigError, invalid};
use crate::problem::parse_x_star_csv;
use serde::{Deserialize, Serialize};

/// `[problem] optimum = { … }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimumConfig {
    /// `‖∇f‖` every descent must reach (default 1e-10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// Descents from different starts (default: one on a convex problem,
    /// else the mean of x0, zero, four random points and each agent's x0,
    /// at most 24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub starts: Option<u64>,
}

/// Default of `problem.optimum.tolerance`.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;

/// Most starts a config may ask for.
pub const MAX_STARTS: u64 = 1000;

/// An `x*` read from `problem.x_star_file`.
#[derive(Debug, Clone, PartialEq)]
pub struct GivenOptimum {
    /// The file, as the config names it (absolute after resolution).
    pub path: String,
    /// Its `d` numbers.
    pub x_star: Vec<f64>,
}

/// The resolved optimum keys.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimumSpec {
    /// `problem.optimum.tolerance`: the search's target, and the `‖∇f‖`
    /// above which a given `x*` is reported as not stationary.
    pub tolerance: f64,
    /// `problem.optimum.starts`; `None`: the default for the problem.
    pub starts: Option<usize>,
    /// `problem.x_star_file`, read.
    pub given: Option<GivenOptimum>,
}

/// Checks the optimum keys and reads `x_star_file` (its path already
/// absolute).
pub(super) fn resolve(
    optimum: Option<&OptimumConfig>,
    x_star_file: Option<&str>,
    dim: usize,
) -> Result<OptimumSpec, ConfigError> {
    let tolerance = positive(
        "problem.optimum.tolerance",
        optimum
            .and_then(|o| o.tolerance)
            .unwrap_or(DEFAULT_TOLERANCE),
    )?;
    let starts = match optimum.and_then(|o| o.starts) {
        Some(_) if x_star_file.is_some() => {
            return Err(invalid(
                "problem.optimum.starts",
                "not used with problem.x_star_file (x* is given, not searched for)",
            ));
        }
        Some(s) if !(1..=MAX_STARTS).contains(&s) => {
            return Err(invalid(
                "problem.optimum.starts",
                format!("must be in 1..={MAX_STARTS}, got {s}"),
            ));
        }
        s => s.map(|s| s as usize),
    };
    let given = match x_star_file {
        Some(f) => Some(GivenOptimum {
            path: f.to_string(),
            x_star: parse_x_star_csv(&read(f)?, f, dim)?,
        }),
        None => None,
    };
    Ok(OptimumSpec {
        tolerance,
        starts,
        given,
    })
}
