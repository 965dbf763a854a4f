//! `optimum`: where `x*` comes from, the evidence for it, and what a
//! reader of the residuals must be told.

use super::fields::nan_as_null;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use shared::problem::{Optimum, PointKind, Source};

/// `optimum`: where `x*` comes from and the evidence that it is the lowest
/// minimum found.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct OptimumSummary {
    /// `search` or `file`.
    pub source: String,
    /// `problem.x_star_file`, when `x*` was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// `problem.optimum.tolerance`.
    pub tolerance: f64,
    /// `‖∇f(x*)‖ ≤ tolerance`.
    pub stationary: bool,
    /// Descents run (0 when given).
    pub starts: usize,
    /// Descents that reached the tolerance.
    pub converged: usize,
    /// Why the search ran no more starts: `convex`, `fixed-count`,
    /// `patience`, `time-budget` or `max-starts` (absent when `x*` was
    /// given, and in summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended: Option<String>,
    /// The patience of an open-ended search: starts without a lower `f`
    /// after which it stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patience: Option<usize>,
    /// Wall time of the search, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search_seconds: Option<f64>,
    /// Distinct stationary points they reached.
    pub stationary_points: usize,
    /// Of them, minima (positive semidefinite Hessian).
    pub minima: usize,
    /// Lowest `f` of a stationary point: `f*`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_best: Option<f64>,
    /// Highest `f` of a stationary point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_worst: Option<f64>,
    /// Lowest `f` of a descent that did not converge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lowest_unconverged_f: Option<f64>,
    /// Smallest eigenvalue of `∇²f(x*)` (Lanczos estimate).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub min_hessian_eigenvalue: f64,
    /// Largest eigenvalue of `∇²f(x*)`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub max_hessian_eigenvalue: f64,
    /// `‖H v − λ v‖` of the smallest Ritz pair: the estimate's error bound.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub eigenvalue_residual: f64,
    /// Hessian-vector products of the estimate.
    pub lanczos_steps: usize,
    /// Whether `∇²f(x*)` is positive definite.
    pub hessian_positive_definite: bool,
    /// `local-minimum`, `flat` or `saddle-or-maximum`.
    pub kind: String,
    /// The distinct stationary points, `x*` first, then by `f`.
    #[serde(default)]
    pub points: Vec<PointSummary>,
}

/// One distinct stationary point of the search.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct PointSummary {
    /// `f` there.
    pub f: f64,
    /// `‖∇f‖` there.
    pub grad_norm: f64,
    /// `local-minimum`, `flat` or `saddle-or-maximum`.
    pub kind: String,
    /// Smallest Hessian eigenvalue there.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub min_hessian_eigenvalue: f64,
    /// `‖x − x*‖`.
    pub distance_to_x_star: f64,
    /// Descents that ended here.
    pub starts: usize,
    /// The first of them (`mean of x0`, `zero`, `random point 2`, `x0 of agent 1`).
    pub first_start: String,
}

fn kind_name(k: PointKind) -> String {
    match k {
        PointKind::Minimum => "local-minimum",
        PointKind::Flat => "flat",
        PointKind::SaddleOrMaximum => "saddle-or-maximum",
    }
    .into()
}

impl OptimumSummary {
    /// The summary of `optimum`.
    pub fn new(optimum: &Optimum) -> Self {
        let e = &optimum.evidence;
        let (source, file) = match &e.source {
            Source::Search => ("search", None),
            Source::File(path) => ("file", Some(path.clone())),
            Source::Absent => ("none", None),
        };
        let fs = e.points.iter().map(|p| p.f);
        Self {
            source: source.into(),
            file,
            tolerance: e.tolerance,
            stationary: optimum.grad_norm <= e.tolerance,
            starts: e.starts,
            converged: e.converged,
            ended: e.ended.map(|x| x.reason.name().to_string()),
            patience: e.ended.and_then(|x| x.patience),
            search_seconds: e.ended.map(|x| x.seconds),
            stationary_points: e.points.len(),
            minima: e.minima(),
            f_best: fs.clone().reduce(f64::min),
            f_worst: fs.reduce(f64::max),
            lowest_unconverged_f: e.lowest_unconverged_f,
            min_hessian_eigenvalue: e.curvature.min_eigenvalue,
            max_hessian_eigenvalue: e.curvature.max_eigenvalue,
            eigenvalue_residual: e.curvature.residual,
            lanczos_steps: e.curvature.steps,
            hessian_positive_definite: e.positive_definite(),
            kind: kind_name(e.curvature.kind()),
            points: e
                .points
                .iter()
                .map(|p| PointSummary {
                    f: p.f,
                    grad_norm: p.grad_norm,
                    kind: kind_name(p.kind),
                    min_hessian_eigenvalue: p.min_hessian_eigenvalue,
                    distance_to_x_star: p.distance_to_x_star,
                    starts: p.starts,
                    first_start: p.first_start.clone(),
                })
                .collect(),
        }
    }

    /// What a reader must know about `x*`, one sentence each: more than
    /// one minimum, a Hessian that is not positive definite, a given `x*`
    /// that is not stationary, a descent that went lower without
    /// converging. Empty when `x*` is an unremarkable minimum.
    pub fn remarks(&self, f_star: f64, grad_norm: f64) -> Vec<Remark> {
        let mut out = Vec::new();
        if self.source == "file" && !self.stationary {
            out.push(Remark::Warning(format!(
                "x* from {} is not a stationary point: ‖∇f(x*)‖ = {grad_norm:.3e} is above problem.optimum.tolerance = {:.1e}, so every R_k is measured against a point that is not an optimum",
                self.file.as_deref().unwrap_or("the x* file"),
                self.tolerance
            )));
        }
        if self.minima > 1 {
            out.push(Remark::Note(format!(
                "the objective has more than one minimum: {} descents from {} starts reached {} distinct local minima, f from {:.6} to {:.6}; x* is the lowest, and every R_k is measured against it",
                self.converged,
                self.starts,
                self.minima,
                self.f_best.unwrap_or(f_star),
                self.f_worst.unwrap_or(f_star)
            )));
        }
        if self.minima >= MANY_MINIMA {
            out.push(Remark::Warning(format!(
                "{} distinct local minima: R_k depends on the chosen x* (the lowest found); an algorithm that settles in another minimum keeps R_k above zero, and another x* would rank the experiments differently",
                self.minima
            )));
        }
        if self.ended.as_deref() == Some("time-budget") {
            out.push(Remark::Warning(format!(
                "the optimum search ran out of problem.optimum.time_budget_s after {} starts: how many it ran, and so x*, depend on this machine's speed",
                self.starts
            )));
        }
        match self.kind.as_str() {
            // away from a stationary point the Hessian tells no saddle
            "saddle-or-maximum" if !self.stationary => out.push(Remark::Warning(format!(
                "the Hessian at x* has a negative eigenvalue ({:.3e})",
                self.min_hessian_eigenvalue
            ))),
            "flat" if !self.stationary => {}
            "saddle-or-maximum" => out.push(Remark::Warning(format!(
                "x* is a saddle or maximum, not a minimum: the smallest Hessian eigenvalue there is {:.3e}",
                self.min_hessian_eigenvalue
            ))),
            "flat" => out.push(Remark::Note(format!(
                "the Hessian at x* is singular (smallest eigenvalue {:.1e}, largest {:.3e}): along a flat direction x* is no isolated minimum, and may be no minimum at all",
                self.min_hessian_eigenvalue, self.max_hessian_eigenvalue
            ))),
            _ => {}
        }
        if let Some(f) = self.lowest_unconverged_f
            && f < f_star
        {
            out.push(Remark::Warning(format!(
                "a descent that did not reach the tolerance stopped at f = {f:.6}, below f* = {f_star:.6}: a lower minimum may exist that the search did not resolve"
            )));
        }
        out
    }
}

/// Distinct minima from which a run warns that `R_k` depends on the
/// chosen `x*`.
pub const MANY_MINIMA: usize = 3;

/// A remark about `x*`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Remark {
    /// Worth knowing.
    Note(String),
    /// The residuals may mislead.
    Warning(String),
}
