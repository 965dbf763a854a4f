//! `summary.json`: what a run did and measured. Documented in README.md.

use serde::{Deserialize, Serialize};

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
    pub kind: shared::config::GraphKind,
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
    /// Messages received before their sender's timestamp, over every
    /// agent (process engine): 0 when all agents share one clock.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_anomalies: Option<u64>,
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
