//! `summary.json`: what a run did and measured. Documented in README.md.

use serde::{Deserialize, Serialize};
use shared::problem::{Optimum, PointKind, Source};

/// The whole file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Version of cpsgd that wrote it.
    pub cpsgd_version: String,
    /// True when the run stopped before every experiment finished.
    pub partial: bool,
    /// Why it is partial.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// `in-process` or `processes`.
    pub engine: String,
    /// `iceoryx2`, `uds`, or `none` in-process.
    pub transport: String,
    /// Where the config came from.
    pub config_source: String,
    /// Agents.
    pub agents: usize,
    /// Dimension.
    pub dim: usize,
    /// Rounds per experiment.
    pub rounds: u64,
    /// Seed.
    pub seed: u64,
    /// The graph.
    pub graph: GraphSummary,
    /// `x*`.
    pub x_star: Vec<f64>,
    /// `f(x*)`.
    pub f_star: f64,
    /// `‖∇f(x*)‖`.
    pub optimum_grad_norm: f64,
    /// How `x*` was found and what the Hessian says there (absent in
    /// summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum: Option<OptimumSummary>,
    /// Residual target of the `*_to_target` fields.
    pub target_residual: f64,
    /// Total wall time, s.
    pub wall_seconds: f64,
    /// One entry per experiment, in config order.
    pub experiments: Vec<ExperimentSummary>,
    /// The paper's claims checked against this run (paper rows only).
    #[serde(default)]
    pub claims: Vec<crate::claims::Claim>,
}

/// Graph figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GraphSummary {
    /// Config kind.
    pub kind: String,
    /// Undirected edges.
    pub edges: usize,
    /// Largest degree.
    pub max_degree: usize,
    /// λ₂ of the unit-weight Laplacian.
    pub laplacian_lambda2: f64,
    /// Spectral gap of the Metropolis matrix.
    pub mixing_spectral_gap: f64,
}

/// One experiment.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExperimentSummary {
    /// Name (also its folder).
    pub name: String,
    /// Algorithm.
    pub algorithm: String,
    /// Compressor label.
    pub compressor: String,
    /// `ok`, `diverged`, `failed` or `stopped`.
    pub status: String,
    /// The error, when not ok.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Rounds asked for.
    pub rounds: u64,
    /// Last round in the trace.
    pub rounds_completed: u64,
    /// `r_k` of the last round.
    pub final_residual: f64,
    /// `R_k` of the last round.
    pub min_residual: f64,
    /// Cumulative nominal bits.
    pub bits: u64,
    /// Cumulative wire bytes, headers included.
    pub wire_bytes: u64,
    /// Payload bytes of one message.
    pub payload_bytes: usize,
    /// Wire bytes of one message (header + payload).
    pub message_bytes: usize,
    /// Nominal bits of one message.
    pub message_bits: u64,
    /// First round with `R_k < target_residual`.
    pub rounds_to_target: Option<u64>,
    /// Bits sent by then.
    pub bits_to_target: Option<u64>,
    /// Wire bytes sent by then.
    pub wire_bytes_to_target: Option<u64>,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Completed rounds per second of wall time (process engine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds_per_second: Option<f64>,
    /// Latency percentiles over every agent and round (process engine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<Latency>,
    /// Bytes all agents published (process engine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bytes_published: Option<u64>,
    /// Bytes delivered to all receivers, one count per directed edge
    /// (process engine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bytes_delivered: Option<u64>,
    /// Largest peak resident memory of any agent process, KiB (process
    /// engine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agent_peak_rss_kib: Option<u64>,
}

/// Latency figures of one experiment, µs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Latency {
    /// One whole round.
    pub round_time: crate::process::latency::Percentiles,
    /// Publishing the own message to holding the last neighbour's.
    pub exchange: crate::process::latency::Percentiles,
    /// Receive time minus the sender's timestamp, every directed edge.
    pub message: crate::process::latency::Percentiles,
    /// Phase: stochastic gradient.
    pub gradient: crate::process::latency::Percentiles,
    /// Phase: compress and encode into shared memory.
    pub encode: crate::process::latency::Percentiles,
    /// Phase: waiting for neighbours.
    pub wait: crate::process::latency::Percentiles,
    /// Phase: decoding neighbours' payloads.
    pub decode: crate::process::latency::Percentiles,
    /// Phase: the update.
    pub step: crate::process::latency::Percentiles,
}

/// A float written as `null` when it is not finite (`serde_json`'s way),
/// read back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// `optimum`: where `x*` comes from and the evidence that it is the lowest
/// minimum found.
#[derive(Debug, Clone, Serialize, Deserialize)]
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
    #[serde(deserialize_with = "nan_if_null")]
    pub min_hessian_eigenvalue: f64,
    /// Largest eigenvalue of `∇²f(x*)`.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_hessian_eigenvalue: f64,
    /// `‖H v − λ v‖` of the smallest Ritz pair: the estimate's error bound.
    #[serde(deserialize_with = "nan_if_null")]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointSummary {
    /// `f` there.
    pub f: f64,
    /// `‖∇f‖` there.
    pub grad_norm: f64,
    /// `local-minimum`, `flat` or `saddle-or-maximum`.
    pub kind: String,
    /// Smallest Hessian eigenvalue there.
    #[serde(deserialize_with = "nan_if_null")]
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
        };
        let fs = e.points.iter().map(|p| p.f);
        Self {
            source: source.into(),
            file,
            tolerance: e.tolerance,
            stationary: optimum.grad_norm <= e.tolerance,
            starts: e.starts,
            converged: e.converged,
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

/// A remark about `x*`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Remark {
    /// Worth knowing.
    Note(String),
    /// The residuals may mislead.
    Warning(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn searched() -> OptimumSummary {
        OptimumSummary {
            source: "search".into(),
            file: None,
            tolerance: 1e-10,
            stationary: true,
            starts: 12,
            converged: 12,
            stationary_points: 1,
            minima: 1,
            f_best: Some(0.5),
            f_worst: Some(0.5),
            lowest_unconverged_f: None,
            min_hessian_eigenvalue: 0.2,
            max_hessian_eigenvalue: 0.3,
            eigenvalue_residual: 1e-12,
            lanczos_steps: 10,
            hessian_positive_definite: true,
            kind: "local-minimum".into(),
            points: Vec::new(),
        }
    }

    fn words(o: &OptimumSummary) -> Vec<String> {
        o.remarks(0.5, 1e-12)
            .into_iter()
            .map(|r| match r {
                Remark::Note(t) => format!("note: {t}"),
                Remark::Warning(t) => format!("warning: {t}"),
            })
            .collect()
    }

    #[test]
    fn remarks_say_what_a_reader_of_the_residuals_must_know() {
        assert!(words(&searched()).is_empty());
        let mut o = searched();
        (o.stationary_points, o.minima, o.f_worst) = (3, 2, Some(0.7));
        let w = words(&o);
        assert_eq!(w.len(), 1);
        assert!(w[0].starts_with("note: the objective has more than one minimum: 12 descents from 12 starts reached 2 distinct local minima, f from 0.500000 to 0.700000"), "{w:?}");
        let mut o = searched();
        (o.kind, o.min_hessian_eigenvalue) = ("saddle-or-maximum".into(), -0.1);
        assert_eq!(
            words(&o),
            [
                "warning: x* is a saddle or maximum, not a minimum: the smallest Hessian eigenvalue there is -1.000e-1"
            ]
        );
        o.kind = "flat".into();
        assert!(words(&o)[0].starts_with("note: the Hessian at x* is singular"));
        let mut o = searched();
        o.lowest_unconverged_f = Some(0.4);
        assert!(words(&o)[0].starts_with("warning: a descent that did not reach the tolerance stopped at f = 0.400000, below f* = 0.500000"));
        o.lowest_unconverged_f = Some(0.6);
        assert!(words(&o).is_empty());
        let mut o = searched();
        (o.source, o.file, o.stationary) = ("file".into(), Some("x.csv".into()), false);
        (o.kind, o.min_hessian_eigenvalue) = ("saddle-or-maximum".into(), -0.1);
        let w = words(&o);
        assert!(
            w[0].starts_with(
                "warning: x* from x.csv is not a stationary point: ‖∇f(x*)‖ = 1.000e-12"
            ),
            "{w:?}"
        );
        assert_eq!(
            w[1],
            "warning: the Hessian at x* has a negative eigenvalue (-1.000e-1)"
        );
    }
}
