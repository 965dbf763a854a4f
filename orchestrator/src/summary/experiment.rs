//! One experiment's entry: its figures, links and latencies, and how it
//! is built from what its trace showed.

use super::fields::{nan, nan_as_null, tagged};
use super::seeds::{SeedFigures, SeedStats};
use super::status::Status;
use hdrhistogram::Histogram;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use shared::algorithm::Algorithm;
use shared::compress::CompressorSpec;
use shared::engine::Instance;
use shared::metrics::Progress;
use shared::wire::HEADER_LEN;

/// One experiment.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ExperimentSummary {
    /// Name (also its folder).
    pub name: String,
    /// The algorithm with its parameters, each a schedule, tagged by its
    /// config name: `{"kind": "dsgd", "eta": {"scale": 0.05, "power":
    /// 0.0}}`.
    #[schemars(schema_with = "tagged::algorithm")]
    pub algorithm: shared::algorithm::Algorithm,
    /// The compressor as a config writes it: `{"kind": "top-k", "k": 2}`.
    #[schemars(schema_with = "tagged::compressor")]
    pub compressor: shared::compress::CompressorSpec,
    /// For display only: the algorithm's name and the compressor's short
    /// label, `cp-sgd · top-2`.
    pub label: String,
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
    #[schemars(with = "Option<f64>")]
    pub final_residual: f64,
    /// `R_k` of the last round.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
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
    /// Messages each agent sends its neighbours per round, in the long
    /// run: 1, or `1 / sync_every` for SPARQ-SGD (`Algorithm::traffic`;
    /// absent in summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub messages_per_round: Option<f64>,
    /// How many of the `rounds` asked for send messages (LEAD: all but
    /// round 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds_with_messages: Option<u64>,
    /// Vectors per message, one payload section each (BEER and C-GT: 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vectors_per_message: Option<usize>,
    /// One line when the method's analysis does not cover the compressor
    /// (`AlgorithmKind::outside_theory`); the experiment ran anyway.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outside_theory: Option<String>,
    /// The event trigger's threshold `c_k`, when the experiment has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger: Option<String>,
    /// Messages the event trigger suppressed, each sent as its header
    /// alone (absent in summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub messages_skipped: Option<u64>,
    /// A classifier's test accuracy at `x̄` in the last round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_accuracy: Option<f64>,
    /// A classifier's mean test loss at `x̄` in the last round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_loss: Option<f64>,
    /// The mean training loss at `x̄` in the last round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_loss: Option<f64>,
    /// First round with `R_k < target_residual` (or the test accuracy
    /// target reached).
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
    #[schemars(with = "Option<f64>")]
    pub time_s: f64,
    /// Traffic per link, on a modelled network whose graph is fixed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<LinkFigures>,
    /// Wall time, s.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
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
    /// Every seed's figures, first first, when the run repeated over
    /// seeds (the figures above are then the first seed's; `status` and
    /// `error` the worst seed's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<SeedFigures>,
    /// The spread of `seeds`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stats: Option<SeedStats>,
}

impl ExperimentSummary {
    /// Messages per round × vectors per message: `1×1`, `1×2`, `1/2×1`;
    /// `None` for a summary of an older version.
    pub fn traffic_label(&self) -> Option<String> {
        let (rate, vectors) = (self.messages_per_round?, self.vectors_per_message?);
        // the rate was written as 1 / every, so that division gives it back
        let every = (1.0 / rate).round();
        let per_round = if rate == 1.0 {
            "1".to_string()
        } else if every > 1.0 && 1.0 / every == rate {
            format!("1/{every}")
        } else {
            format!("{rate}")
        };
        Some(format!("{per_round}×{vectors}"))
    }

    /// Its name in a figure's legend: `LEAD-top2 · 1×1`.
    pub fn legend_label(&self) -> String {
        match self.traffic_label() {
            Some(t) => format!("{} · {t}", self.name),
            None => self.name.clone(),
        }
    }
}

/// Traffic on the modelled links of one experiment.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct LinkFigures {
    /// Wire bytes each directed edge carried (every edge carries one
    /// message per round; all messages of an experiment have one size).
    pub bytes_per_directed_edge: u64,
    /// The busiest transmitter: `[from, to]`, `from == to` for an
    /// agent's shared uplink or broadcast.
    pub busiest_link: [usize; 2],
    /// Its busy time over the experiment's `time_s`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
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
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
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

/// An experiment's display label: `cp-sgd · top-2`.
pub fn label(algorithm: &Algorithm, compressor: &CompressorSpec) -> String {
    format!("{} · {}", algorithm.kind().name(), compressor.label())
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
    let size = spec
        .message_size(inst.plan.problem.dim, inst.plan.config.wire_float)
        .expect("validated by the plan");
    let traffic = spec.params.algorithm.traffic();
    let last = progress.last;
    let (status, error) = match (status, progress.growth.verdict()) {
        (Status::Ok, Some(why)) => (Status::Growing, Some(why)),
        _ => (status, error),
    };
    ExperimentSummary {
        name: spec.name.clone(),
        algorithm: spec.params.algorithm,
        compressor: spec.compressor,
        label: label(&spec.params.algorithm, &spec.compressor),
        status,
        error,
        rounds: inst.plan.rounds(),
        rounds_completed: last.map_or(0, |r| r.round),
        final_residual: last.map_or(f64::NAN, |r| r.residual),
        min_residual: last.map_or(f64::NAN, |r| r.min_residual),
        bits: last.map_or(0, |r| r.bits),
        wire_bytes: last.map_or(0, |r| r.wire_bytes),
        payload_bytes: size.payload_bytes,
        message_bytes: size.payload_bytes + HEADER_LEN,
        message_bits: size.nominal_bits,
        messages_per_round: Some(traffic.messages_per_round()),
        rounds_with_messages: Some(traffic.messages_in(inst.plan.rounds())),
        vectors_per_message: Some(traffic.sections),
        outside_theory: spec
            .kind()
            .outside_theory(&spec.compressor, inst.plan.problem.dim),
        trigger: spec.params.trigger.map(|c| format!("c_k = {c}")),
        messages_skipped: last.and_then(|r| r.messages_skipped),
        test_accuracy: last.and_then(|r| r.test_accuracy).filter(|v| v.is_finite()),
        test_loss: last.and_then(|r| r.test_loss).filter(|v| v.is_finite()),
        train_loss: last.map(|r| r.train_loss).filter(|v| v.is_finite()),
        rounds_to_target: progress.hit.map(|h| h.round),
        bits_to_target: progress.hit.map(|h| h.bits),
        wire_bytes_to_target: progress.hit.map(|h| h.wire_bytes),
        seconds_to_target: progress.hit.map(|h| h.time_s).filter(|t| t.is_finite()),
        time_s: last.map_or(f64::NAN, |r| r.time_s),
        // the figures assume every edge carries one message per round: not
        // on a graph that changes
        links: inst
            .plan
            .network
            .as_ref()
            .filter(|_| inst.plan.changing_graph().is_none())
            .and_then(|net| {
                let rounds = last.map_or(0, |r| r.round);
                let bytes = (size.payload_bytes + HEADER_LEN) as u64;
                LinkFigures::new(
                    net,
                    &inst.plan.graph,
                    bytes,
                    spec.params.algorithm.messages_in(rounds),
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
        seeds: Vec::new(),
        stats: None,
    }
}

impl SeedFigures {
    /// The figures of `e`, one seed's entry.
    pub fn of(seed: u64, e: &ExperimentSummary) -> Self {
        Self {
            seed,
            status: e.status,
            error: e.error.clone(),
            rounds_completed: e.rounds_completed,
            final_residual: e.final_residual,
            min_residual: e.min_residual,
            rounds_to_target: e.rounds_to_target,
            bits_to_target: e.bits_to_target,
            wire_bytes_to_target: e.wire_bytes_to_target,
            seconds_to_target: e.seconds_to_target,
            time_s: e.time_s,
            wall_seconds: e.wall_seconds,
            test_accuracy: e.test_accuracy,
        }
    }
}
