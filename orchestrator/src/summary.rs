//! `summary.json`: what a run did and measured, documented in README.md.
//! This module owns the format: its types (with the claims' and the
//! latency percentiles'), building an experiment's entry, and reading a
//! file back. Everything that writes or reads a summary goes through it.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use shared::engine::Instance;
use shared::metrics::Progress;
use shared::problem::{Optimum, PointKind, Source};
use shared::wire::HEADER_LEN;

/// Parses `summary.json`.
pub fn parse(text: &str) -> anyhow::Result<Summary> {
    serde_json::from_str(text).map_err(|e| anyhow::anyhow!("not a cpsgd summary: {e}"))
}

/// `serde_json` writes a NaN or infinite float as `null` (a failed
/// experiment without a trace has NaN residuals); such a field reads back
/// as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(*v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// The same for every element of a list.
    pub mod vec {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
            v.serialize(s)
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
            let v = Vec::<Option<f64>>::deserialize(d)?;
            Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
        }
    }
}

fn nan() -> f64 {
    f64::NAN
}

/// Which engine ran the agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    /// One `cpsgd-node` process per agent.
    Processes,
    /// Every agent in one process.
    InProcess,
}

impl Engine {
    /// Its name in summaries and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Processes => "processes",
            Engine::InProcess => "in-process",
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How an experiment ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Every round ran.
    Ok,
    /// Every round ran, but the raw residual grows (a warning: the running
    /// minimum `R_k` hides it).
    Growing,
    /// An iterate became NaN or infinite.
    Diverged,
    /// It could not run to the end (an agent failed, a file not written).
    Failed,
    /// The run was stopped (a signal, or the run ended first).
    Stopped,
}

impl Status {
    /// Its name in `summary.json` and `sweep.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Growing => "growing",
            Status::Diverged => "diverged",
            Status::Failed => "failed",
            Status::Stopped => "stopped",
        }
    }
}

impl Status {
    /// True when every round ran (`ok`, or `growing` with its warning).
    pub fn finished(self) -> bool {
        matches!(self, Status::Ok | Status::Growing)
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The transport a run used: its name, or `none` in-process.
mod transport_name {
    use node::transport::TransportKind;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<TransportKind>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(t) => t.serialize(s),
            None => s.serialize_str("none"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<TransportKind>, D::Error> {
        let name = String::deserialize(d)?;
        if name == "none" {
            return Ok(None);
        }
        TransportKind::deserialize(serde::de::value::StrDeserializer::<D::Error>::new(&name))
            .map(Some)
    }
}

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
    pub engine: Engine,
    /// `iceoryx2`, `uds`, or `none` in-process.
    #[serde(with = "transport_name")]
    pub transport: Option<node::transport::TransportKind>,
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
    #[serde(with = "nan_as_null::vec")]
    pub x_star: Vec<f64>,
    /// `f(x*)`.
    #[serde(with = "nan_as_null")]
    pub f_star: f64,
    /// `‖∇f(x*)‖`.
    #[serde(with = "nan_as_null")]
    pub optimum_grad_norm: f64,
    /// How `x*` was found and what the Hessian says there (absent in
    /// summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum: Option<OptimumSummary>,
    /// The resolved `[network]`, when the run modelled one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<shared::config::NetworkConfig>,
    /// Residual target of the `*_to_target` fields.
    #[serde(with = "nan_as_null")]
    pub target_residual: f64,
    /// For a relative target, the fraction of `r_0` it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_relative: Option<f64>,
    /// `r_0 = Σ_i ‖x_i,0 − x*‖²`.
    #[serde(default = "nan", with = "nan_as_null")]
    pub initial_residual: f64,
    /// Total wall time, s.
    #[serde(with = "nan_as_null")]
    pub wall_seconds: f64,
    /// One entry per experiment, in config order.
    pub experiments: Vec<ExperimentSummary>,
    /// The paper's claims checked against this run (paper rows only).
    #[serde(default)]
    pub claims: Vec<Claim>,
}

impl Summary {
    /// The target as the page says it: `0.5`, or `0.01 r_0 = 1.694e-1`.
    pub fn target_text(&self) -> String {
        match self.target_relative {
            Some(f) => format!("{f} r_0 = {:.3e}", self.target_residual),
            None => self.target_residual.to_string(),
        }
    }

    /// Bytes delivered by `e`: measured by the process engine, else every
    /// broadcast counted once per receiving neighbour (2 × edges × message
    /// × rounds).
    pub fn bytes_delivered(&self, e: &ExperimentSummary) -> u64 {
        e.bytes_delivered.unwrap_or_else(|| {
            2 * self.graph.edges as u64 * e.message_bytes as u64 * e.rounds_completed
        })
    }
}

/// Graph figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GraphSummary {
    /// Config kind.
    pub kind: shared::config::GraphKind,
    /// Undirected edges.
    pub edges: usize,
    /// Largest degree.
    pub max_degree: usize,
    /// λ₂ of the unit-weight Laplacian.
    #[serde(with = "nan_as_null")]
    pub laplacian_lambda2: f64,
    /// Spectral gap of the Metropolis matrix.
    #[serde(with = "nan_as_null")]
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
    /// How it ended.
    pub status: Status,
    /// The error, when not ok.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Rounds asked for.
    pub rounds: u64,
    /// Last round in the trace.
    pub rounds_completed: u64,
    /// `r_k` of the last round.
    #[serde(with = "nan_as_null")]
    pub final_residual: f64,
    /// `R_k` of the last round.
    #[serde(with = "nan_as_null")]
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
    /// `time_s` by then: seconds from round 0 (absent in summaries of
    /// older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds_to_target: Option<f64>,
    /// `time_s` of the last round (null in summaries of older versions).
    #[serde(with = "nan_as_null", default = "nan")]
    pub time_s: f64,
    /// Traffic per link, on a modelled network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<LinkFigures>,
    /// Wall time, s.
    #[serde(with = "nan_as_null")]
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
    /// Messages received before their sender's timestamp, over every
    /// agent (process engine): 0 when all agents share one clock.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_anomalies: Option<u64>,
}

/// Traffic on the modelled links of one experiment.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkFigures {
    /// Wire bytes each directed edge carried (every edge carries one
    /// message per round; all messages of an experiment have one size).
    pub bytes_per_directed_edge: u64,
    /// The busiest transmitter: `[from, to]`, `from == to` for an
    /// agent's shared uplink or broadcast.
    pub busiest_link: [usize; 2],
    /// Its busy time over the experiment's `time_s`.
    #[serde(with = "nan_as_null")]
    pub busiest_link_utilisation: f64,
}

impl LinkFigures {
    /// The figures of `rounds` rounds of `message_bytes` messages over
    /// `time_s` seconds.
    pub fn new(
        net: &shared::links::Network,
        graph: &shared::graph::Graph,
        message_bytes: u64,
        rounds: u64,
        time_s: f64,
    ) -> Option<Self> {
        let (from, to, busy) = net.busiest(graph, message_bytes, rounds)?;
        Some(Self {
            bytes_per_directed_edge: message_bytes * rounds,
            busiest_link: [from, to],
            busiest_link_utilisation: if time_s > 0.0 {
                busy as f64 / 1e9 / time_s
            } else {
                f64::NAN
            },
        })
    }
}

/// Latency figures of one experiment, µs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Latency {
    /// One whole round.
    pub round_time: Percentiles,
    /// Publishing the own message to holding the last neighbour's.
    pub exchange: Percentiles,
    /// Receive time minus the sender's timestamp, every directed edge.
    pub message: Percentiles,
    /// Phase: stochastic gradient.
    pub gradient: Percentiles,
    /// Phase: compress and encode into shared memory.
    pub encode: Percentiles,
    /// Phase: waiting for neighbours.
    pub wait: Percentiles,
    /// Phase: decoding neighbours' payloads.
    pub decode: Percentiles,
    /// Phase: the update.
    pub step: Percentiles,
}

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// From a histogram of nanoseconds.
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1000.0;
        Self {
            count: h.len(),
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: h.max() as f64 / 1000.0,
        }
    }
}

/// How a claim of the paper fares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Both figures agree with the claim.
    Holds,
    /// One figure agrees, the other does not.
    Mixed,
    /// Neither figure agrees.
    DoesNotHold,
}

impl Verdict {
    /// Plain words.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Mixed => "holds only in part",
            Verdict::DoesNotHold => "does not hold",
        }
    }
}

/// One claim and what this run says of it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Claim {
    /// The claim, in the paper's terms.
    pub claim: String,
    /// The row the claim is about.
    pub subject: String,
    /// Whether `subject` is a row of the paper's table as printed.
    pub as_printed: bool,
    /// The verdict.
    pub verdict: Verdict,
    /// The figures behind it.
    pub evidence: String,
}

/// The summary entry of experiment `index` from what its trace showed.
pub fn experiment_summary(
    inst: &Instance,
    index: usize,
    progress: &Progress,
    status: Status,
    error: Option<String>,
    wall_seconds: f64,
) -> ExperimentSummary {
    let spec = &inst.plan.experiments[index];
    let codec = spec
        .compressor
        .build(inst.plan.problem.dim, inst.plan.config.wire_float)
        .expect("validated by the plan");
    let last = progress.last;
    let (status, error) = match (status, progress.growth.verdict()) {
        (Status::Ok, Some(why)) => (Status::Growing, Some(why)),
        _ => (status, error),
    };
    ExperimentSummary {
        name: spec.name.clone(),
        algorithm: spec.kind.name().into(),
        compressor: spec.compressor.label(),
        status,
        error,
        rounds: inst.plan.rounds(),
        rounds_completed: last.map_or(0, |r| r.round),
        final_residual: last.map_or(f64::NAN, |r| r.residual),
        min_residual: last.map_or(f64::NAN, |r| r.min_residual),
        bits: last.map_or(0, |r| r.bits),
        wire_bytes: last.map_or(0, |r| r.wire_bytes),
        payload_bytes: codec.payload_len(),
        message_bytes: codec.payload_len() + HEADER_LEN,
        message_bits: codec.nominal_bits(),
        rounds_to_target: progress.hit.map(|h| h.round),
        bits_to_target: progress.hit.map(|h| h.bits),
        wire_bytes_to_target: progress.hit.map(|h| h.wire_bytes),
        seconds_to_target: progress.hit.map(|h| h.time_s).filter(|t| t.is_finite()),
        time_s: last.map_or(f64::NAN, |r| r.time_s),
        links: inst.plan.network.as_ref().and_then(|net| {
            let rounds = last.map_or(0, |r| r.round);
            let bytes = (codec.payload_len() + HEADER_LEN) as u64;
            LinkFigures::new(
                net,
                &inst.plan.graph,
                bytes,
                rounds,
                last.map_or(0.0, |r| r.time_s),
            )
        }),
        wall_seconds,
        rounds_per_second: None,
        latency: None,
        bytes_published: None,
        bytes_delivered: None,
        agent_peak_rss_kib: None,
        clock_anomalies: None,
    }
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
    #[serde(with = "nan_as_null")]
    pub min_hessian_eigenvalue: f64,
    /// Largest eigenvalue of `∇²f(x*)`.
    #[serde(with = "nan_as_null")]
    pub max_hessian_eigenvalue: f64,
    /// `‖H v − λ v‖` of the smallest Ritz pair: the estimate's error bound.
    #[serde(with = "nan_as_null")]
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
    #[serde(with = "nan_as_null")]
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
