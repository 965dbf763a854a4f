//! The keys of `[problem]` that steer the optimum `x*`: `optimum =
//! { tolerance, starts, patience, time_budget_s }` for the search, or
//! `x_star_file` for an `x*` given instead.

use super::checks::{positive, read};
use super::error::{ConfigError, invalid};
use crate::problem::{
    DEFAULT_PATIENCE, DEFAULT_TIME_BUDGET_S, MAX_STARTS, SearchRule, parse_x_star_csv,
};
use serde::{Deserialize, Serialize};

/// `[problem] optimum = { … }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimumConfig {
    /// `‖∇f‖` every descent must reach (default 1e-10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// A fixed count of descents from different starts (default: one on a
    /// convex problem, else open-ended: see `patience`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub starts: Option<u64>,
    /// Without `starts`, on a problem that may be nonconvex: after the
    /// default starts (the mean of x0, zero, four random points and each
    /// agent's x0, at most 24), more random starts until the lowest `f`
    /// has not improved for this many (default 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patience: Option<u64>,
    /// Seconds after which an open-ended search starts no more descents
    /// (default 60).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_budget_s: Option<f64>,
}

/// Default of `problem.optimum.tolerance`.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;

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
    /// `problem.optimum.patience`.
    pub patience: usize,
    /// `problem.optimum.time_budget_s`.
    pub time_budget_s: f64,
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
    let count = |key: &str, v: Option<u64>| -> Result<Option<usize>, ConfigError> {
        match v {
            Some(_) if x_star_file.is_some() => Err(invalid(
                key,
                "not used with problem.x_star_file (x* is given, not searched for)",
            )),
            Some(s) if !(1..=MAX_STARTS as u64).contains(&s) => Err(invalid(
                key,
                format!("must be in 1..={MAX_STARTS}, got {s}"),
            )),
            s => Ok(s.map(|s| s as usize)),
        }
    };
    let starts = count("problem.optimum.starts", optimum.and_then(|o| o.starts))?;
    let patience = count("problem.optimum.patience", optimum.and_then(|o| o.patience))?;
    if starts.is_some() && patience.is_some() {
        return Err(invalid(
            "problem.optimum.patience",
            "not used with problem.optimum.starts (a fixed count of starts)",
        ));
    }
    let time_budget_s = positive(
        "problem.optimum.time_budget_s",
        optimum
            .and_then(|o| o.time_budget_s)
            .unwrap_or(DEFAULT_TIME_BUDGET_S),
    )?;
    // a duration holds at most about 1.8e19 s
    if time_budget_s > 1e9 {
        return Err(invalid(
            "problem.optimum.time_budget_s",
            format!("must be at most 1e9 s, got {time_budget_s}"),
        ));
    }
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
        patience: patience.unwrap_or(DEFAULT_PATIENCE),
        time_budget_s,
        given,
    })
}

impl OptimumSpec {
    /// When the search stops.
    pub fn rule(&self) -> SearchRule {
        SearchRule {
            tolerance: self.tolerance,
            starts: self.starts,
            patience: self.patience,
            budget: std::time::Duration::from_secs_f64(self.time_budget_s),
        }
    }
}
