//! A run repeated over seeds: each seed's figures and their spread.

use super::fields::{nan, nan_as_null};
use super::status::Status;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One seed of a run repeated over seeds: what differs between seeds
/// besides the experiments (the data, `x*`, `r_0` and so a relative target
/// come from the seed).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// `f(x*)` of this seed's problem.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub f_star: f64,
    /// `‖∇f(x*)‖`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub optimum_grad_norm: f64,
    /// `r_0`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub initial_residual: f64,
    /// The residual target of this seed's `*_to_target` figures.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub target_residual: f64,
}

/// One experiment's figures for one seed: the fields of the same names of
/// a single-seed run with that seed.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SeedFigures {
    /// The seed.
    pub seed: u64,
    /// How it ended.
    pub status: Status,
    /// The error, when not ok.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Last round in the trace.
    pub rounds_completed: u64,
    /// `r_k` of the last round.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub final_residual: f64,
    /// `R_K`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub min_residual: f64,
    /// First round with `R_k` below this seed's target.
    pub rounds_to_target: Option<u64>,
    /// Bits sent by then.
    pub bits_to_target: Option<u64>,
    /// Wire bytes sent by then.
    pub wire_bytes_to_target: Option<u64>,
    /// `time_s` by then.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds_to_target: Option<f64>,
    /// `time_s` of the last round.
    #[serde(with = "nan_as_null", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub time_s: f64,
    /// Wall time, s.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub wall_seconds: f64,
    /// A classifier's test accuracy at `x̄` in the last round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_accuracy: Option<f64>,
}

/// Mean, standard deviation, smallest and largest of one figure over the
/// seeds that have it: residuals over the seeds where they are finite,
/// `*_to_target` over the seeds that reached the target (`n` says how many;
/// a seed that never reached it is left out, not counted as the last round).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Spread {
    /// Seeds the figures are over.
    pub n: usize,
    /// Mean (null when `n` is 0).
    pub mean: Option<f64>,
    /// Sample standard deviation, `n − 1` in the denominator (null when
    /// `n` < 2).
    pub sd: Option<f64>,
    /// Smallest.
    pub min: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    /// The spread of `values`, the finite ones only.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                n,
                mean: None,
                sd: None,
                min: None,
                max: None,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (n > 1).then(|| {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        });
        Self {
            n,
            mean: Some(mean),
            sd,
            min: v.iter().copied().reduce(f64::min),
            max: v.iter().copied().reduce(f64::max),
        }
    }
}

/// An experiment's figures over its seeds.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SeedStats {
    /// Seeds run.
    pub seeds: usize,
    /// `R_K`.
    pub min_residual: Spread,
    /// The last round's `r_k`.
    pub final_residual: Spread,
    /// Over the seeds that reached the target (`n` of them).
    pub rounds_to_target: Spread,
    /// Over the seeds that reached the target.
    pub bits_to_target: Spread,
    /// Over the seeds that reached the target.
    pub wire_bytes_to_target: Spread,
    /// Over the seeds that reached the target with a time.
    pub seconds_to_target: Spread,
    /// A classifier's final test accuracy, over the seeds that have one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_accuracy: Option<Spread>,
}

impl SeedStats {
    /// The stats of `seeds`.
    pub fn of(seeds: &[SeedFigures]) -> Self {
        let count = |f: fn(&SeedFigures) -> Option<u64>| {
            Spread::of(seeds.iter().filter_map(f).map(|v| v as f64))
        };
        Self {
            seeds: seeds.len(),
            min_residual: Spread::of(seeds.iter().map(|s| s.min_residual)),
            final_residual: Spread::of(seeds.iter().map(|s| s.final_residual)),
            rounds_to_target: count(|s| s.rounds_to_target),
            bits_to_target: count(|s| s.bits_to_target),
            wire_bytes_to_target: count(|s| s.wire_bytes_to_target),
            seconds_to_target: Spread::of(seeds.iter().filter_map(|s| s.seconds_to_target)),
            test_accuracy: seeds
                .iter()
                .any(|s| s.test_accuracy.is_some())
                .then(|| Spread::of(seeds.iter().filter_map(|s| s.test_accuracy))),
        }
    }
}
