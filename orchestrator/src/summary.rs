//! `summary.json`: what a run did and measured, documented in docs/reference/summary.md
//! (its JSON Schema is generated from these types).
//! This module owns the format: its types (with the claims' and the
//! latency percentiles'), building an experiment's entry, and reading a
//! file back. Everything that writes or reads a summary goes through it.

use hdrhistogram::Histogram;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use shared::algorithm::Algorithm;
use shared::compress::CompressorSpec;
use shared::engine::Instance;
use shared::metrics::Progress;
use shared::problem::{Optimum, PointKind, Source};
use shared::wire::HEADER_LEN;

/// Parses `summary.json`. An `x*` written beside it (`x_star_file`) is
/// not read: [`read`] reads both.
pub fn parse(text: &str) -> anyhow::Result<Summary> {
    serde_json::from_str(text).map_err(|e| match older_label(text) {
        Some(field) => anyhow::anyhow!(
            "{field} is a label, as an older cpsgd wrote it; this one reads an experiment's \
             algorithm and compressor as data: re-run the config to write a new summary.json"
        ),
        None => anyhow::anyhow!("not a cpsgd summary: {e}"),
    })
}

/// The first experiment field of `text` that holds a display label where
/// this version writes data (`"algorithm": "cp-sgd"`, `"compressor":
/// "top-2"`): `experiments[0].algorithm = "cp-sgd"`. Labels are never
/// parsed back into data.
fn older_label(text: &str) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(text).ok()?;
    let experiments = v.get("experiments")?.as_array()?;
    experiments.iter().enumerate().find_map(|(i, e)| {
        ["algorithm", "compressor"].into_iter().find_map(|field| {
            let label = e.get(field)?.as_str()?;
            Some(format!("experiments[{i}].{field} = {label:?}"))
        })
    })
}

/// The summary's file name in a run folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// Where a large `x*` goes, beside the summary: one number per line.
pub const X_STAR_FILE: &str = "x_star.csv";

/// Largest `d` whose `x*` the summary holds inline; a larger one is
/// written to [`X_STAR_FILE`] (at d = 10^6 it would be 25 MB of JSON).
pub const X_STAR_INLINE_MAX: usize = 10_000;

/// Writes `summary.json` into the run folder `dir` and, when `d` is above
/// [`X_STAR_INLINE_MAX`], `x*` into [`X_STAR_FILE`] beside it (first, so
/// a summary never names a file not yet written). An `x*` with a
/// non-finite entry stays inline: the CSV holds only numbers.
pub fn write(dir: &std::path::Path, summary: &Summary) -> anyhow::Result<()> {
    let beside =
        summary.x_star.len() > X_STAR_INLINE_MAX && summary.x_star.iter().all(|v| v.is_finite());
    let json = if beside {
        crate::output::write_atomic(
            &dir.join(X_STAR_FILE),
            x_star_csv(&summary.x_star).as_bytes(),
        )?;
        let mut s = summary.clone();
        s.x_star = Vec::new();
        s.x_star_file = Some(X_STAR_FILE.to_string());
        serde_json::to_string_pretty(&s)
    } else {
        serde_json::to_string_pretty(summary)
    }
    .expect("a summary serializes");
    crate::output::write_atomic(&dir.join(SUMMARY_FILE), json.as_bytes())
}

/// `x*` as [`X_STAR_FILE`] holds it: a comment, then one number per line
/// in shortest round-trip form (what `problem.x_star_file` reads back).
pub fn x_star_csv(x: &[f64]) -> String {
    use std::fmt::Write as _;
    let mut out = format!("# x*: {} numbers, one per line\n", x.len());
    for v in x {
        let _ = writeln!(out, "{v:e}");
    }
    out
}

/// Reads the summary of the run folder `dir`, with its `x*` from the file
/// it names when it is not inline.
pub fn read(dir: &std::path::Path) -> anyhow::Result<Summary> {
    use anyhow::Context as _;
    let path = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut summary = parse(&text).with_context(|| format!("{}", path.display()))?;
    if let Some(name) = summary.x_star_file.clone() {
        // a bare file name: a summary does not point outside its folder
        if std::path::Path::new(&name).file_name() != Some(std::ffi::OsStr::new(&name)) {
            anyhow::bail!(
                "{}: x_star_file = {name:?} is not a file name in the run folder",
                path.display()
            );
        }
        let file = dir.join(&name);
        let text = std::fs::read_to_string(&file).with_context(|| {
            format!("cannot read {} (x* of {})", file.display(), path.display())
        })?;
        summary.x_star = shared::problem::parse_x_star_csv(&text, &name, summary.dim)
            .with_context(|| format!("{}", file.display()))?;
    }
    Ok(summary)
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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

/// How the run as a whole ended: what its exit code says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    /// Every experiment finished (exit 0; `growing` ones with a warning).
    #[default]
    Ok,
    /// Stopped before every experiment finished: a signal, or a seed that
    /// did not run (exit 1).
    Partial,
    /// An experiment or an agent failed, or the run failed before any
    /// experiment started, as when no agent joined (exit 1).
    Failed,
}

/// The whole file.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct Summary {
    /// Version of cpsgd that wrote it.
    pub cpsgd_version: String,
    /// How the run ended (absent in summaries of older versions: `ok`).
    #[serde(default)]
    pub status: RunStatus,
    /// True when the run stopped before every experiment finished.
    pub partial: bool,
    /// Why it is partial or, for a run that failed before any
    /// experiment, why it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// `in-process` or `processes`.
    pub engine: Engine,
    /// `iceoryx2`, `uds`, or `none` in-process.
    #[serde(with = "transport_name")]
    #[schemars(with = "String")]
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
    /// `x*`; absent from the file when `x_star_file` holds it.
    #[serde(
        default,
        skip_serializing_if = "Vec::is_empty",
        with = "nan_as_null::vec"
    )]
    #[schemars(with = "Vec<Option<f64>>")]
    pub x_star: Vec<f64>,
    /// The file beside the summary that holds `x*` (above
    /// [`X_STAR_INLINE_MAX`] numbers); absent when `x_star` holds it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_star_file: Option<String>,
    /// `f(x*)`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub f_star: f64,
    /// `‖∇f(x*)‖`.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub optimum_grad_norm: f64,
    /// How `x*` was found and what the Hessian says there (absent in
    /// summaries of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum: Option<OptimumSummary>,
    /// What `[dynamics]` and `graph.time_varying` change, when they do.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<DynamicsSummary>,
    /// The resolved `[network]`, when the run modelled one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Option<serde_json::Map<String, serde_json::Value>>")]
    pub network: Option<shared::config::NetworkConfig>,
    /// Residual target of the `*_to_target` fields.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub target_residual: f64,
    /// For a relative target, the fraction of `r_0` it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_relative: Option<f64>,
    /// The test accuracy of the `*_to_target` fields instead, with
    /// `[report] target = { test_accuracy = … }`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_test_accuracy: Option<f64>,
    /// `r_0 = Σ_i ‖x_i,0 − x*‖²`.
    #[serde(default = "nan", with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub initial_residual: f64,
    /// Total wall time, s.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub wall_seconds: f64,
    /// One entry per experiment, in config order.
    pub experiments: Vec<ExperimentSummary>,
    /// The paper's claims checked against this run (paper rows only).
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// The seeds run, first first, when the run repeated over seeds (the
    /// fields above are the first seed's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<SeedRun>,
    /// For a grid point of a sweep, the sweep's page relative to this
    /// folder (`../../index.html`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_page: Option<String>,
    /// Per agent on another host than the orchestrator (or that joined
    /// it): its clock's offset, measured at the start (of the first seed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clock_offsets: Vec<AgentClock>,
}

/// An agent's clock against the orchestrator's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct AgentClock {
    /// The agent.
    pub agent: usize,
    /// Its `CLOCK_MONOTONIC` minus the orchestrator's, ns.
    pub offset_ns: i64,
    /// Half the round trip of the exchange the offset comes from: the
    /// true offset is within this of `offset_ns`, ns.
    pub uncertainty_ns: u64,
}

impl Summary {
    /// Whether the run had an `x*` (and so residuals): not for a
    /// problem without a unique minimiser.
    pub fn has_x_star(&self) -> bool {
        self.optimum.as_ref().is_none_or(|o| o.source != "none") && self.f_star.is_finite()
    }

    /// Whether any experiment has a test accuracy (a classifier's run).
    pub fn has_test_accuracy(&self) -> bool {
        self.experiments.iter().any(|e| e.test_accuracy.is_some())
    }

    /// The target as the page says it: `0.5`, or `0.01 r_0 = 1.694e-1`,
    /// or `test accuracy ≥ 0.9`.
    pub fn target_text(&self) -> String {
        if let Some(a) = self.target_test_accuracy {
            return format!("test accuracy ≥ {a}");
        }
        match self.target_relative {
            Some(f) => format!("{f} r_0 = {:.3e}", self.target_residual),
            None => self.target_residual.to_string(),
        }
    }

    /// Bytes delivered by `e`: measured by the process engine, else every
    /// broadcast counted once per receiving neighbour (2 × edges × message
    /// × rounds); `None` when that count does not hold, on a graph that
    /// changes or with an event trigger, and nothing was measured.
    pub fn bytes_delivered(&self, e: &ExperimentSummary) -> Option<u64> {
        let changes = self
            .dynamics
            .as_ref()
            .is_some_and(|d| d.graph_changes.is_some());
        e.bytes_delivered.or_else(|| {
            (!changes && e.trigger.is_none())
                .then(|| 2 * self.graph.edges as u64 * e.message_bytes as u64 * e.rounds_completed)
        })
    }
}

/// Networks that change.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct DynamicsSummary {
    /// How the graph changes from round to round, in words; `None` when
    /// it does not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph_changes: Option<String>,
    /// The agents that straggle.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stragglers: Vec<usize>,
}

impl DynamicsSummary {
    /// The summary of `d`; `None` when nothing changes.
    pub fn of(d: &shared::dynamics::Dynamics) -> Option<Self> {
        let s = Self {
            graph_changes: d.graph_changes(),
            stragglers: d.straggler_agents(),
        };
        (s.graph_changes.is_some() || !s.stragglers.is_empty()).then_some(s)
    }
}

/// Graph figures.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct GraphSummary {
    /// Config kind.
    #[schemars(with = "String")]
    pub kind: shared::config::GraphKind,
    /// Undirected edges.
    pub edges: usize,
    /// Largest degree.
    pub max_degree: usize,
    /// λ₂ of the unit-weight Laplacian.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub laplacian_lambda2: f64,
    /// Spectral gap of the Metropolis matrix.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub mixing_spectral_gap: f64,
}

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

/// How a claim of the paper fares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct Claim {
    /// The claim, in the paper's terms.
    pub claim: String,
    /// The row the claim is about.
    pub subject: String,
    /// Whether `subject` is a row of the paper's table as printed.
    pub as_printed: bool,
    /// The verdict.
    pub verdict: Verdict,
    /// The figures behind it (with seeds: the count, then the first
    /// seed's figures).
    pub evidence: String,
    /// The verdict of every seed it was judged on, when the run repeated
    /// over seeds (`verdict` is then `holds` only if every seed's is).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<SeedVerdict>,
}

impl Claim {
    /// The verdict in words: `holds`, or with seeds `holds in 9 of 10 seeds`.
    pub fn verdict_text(&self) -> String {
        if self.seeds.is_empty() {
            return self.verdict.words().to_string();
        }
        let holds = self
            .seeds
            .iter()
            .filter(|v| v.verdict == Verdict::Holds)
            .count();
        format!("holds in {holds} of {} seeds", self.seeds.len())
    }
}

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

/// A claim's verdict on one seed.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SeedVerdict {
    /// The seed.
    pub seed: u64,
    /// Its verdict.
    pub verdict: Verdict,
    /// Its figures.
    pub evidence: String,
}

/// An experiment's display label: `cp-sgd · top-2`.
pub fn label(algorithm: &Algorithm, compressor: &CompressorSpec) -> String {
    format!("{} · {}", algorithm.kind().name(), compressor.label())
}

/// The schemas of the fields tagged by `kind`: an object whose `kind` is
/// one of the names the code lists, with that kind's own keys.
mod tagged {
    use schemars::{Schema, SchemaGenerator, json_schema};
    use shared::algorithm::AlgorithmKind;
    use shared::compress::CodecId;

    fn of(kinds: Vec<&'static str>) -> Schema {
        json_schema!({
            "type": "object",
            "required": ["kind"],
            "properties": { "kind": { "type": "string", "enum": kinds } },
            "additionalProperties": true
        })
    }

    pub fn algorithm(_: &mut SchemaGenerator) -> Schema {
        of(AlgorithmKind::ALL.iter().map(|k| k.name()).collect())
    }

    pub fn compressor(_: &mut SchemaGenerator) -> Schema {
        of(CodecId::ALL.iter().map(|c| c.name()).collect())
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_experiment_says_what_it_sends_and_where_its_analysis_stops() {
        let experiments = [
            (
                "lead-top2",
                "lead",
                "{ kind = \"top-k\", k = 2 }",
                "gamma = 1.0\nalpha = 0.05",
            ),
            (
                "lead-qsgd",
                "lead",
                "{ kind = \"qsgd\", levels = 4 }",
                "gamma = 1.0\nalpha = 0.05",
            ),
            (
                "beer-top2",
                "beer",
                "{ kind = \"top-k\", k = 2 }",
                "gamma = 0.3",
            ),
            (
                "sparq-top2",
                "sparq-sgd",
                "{ kind = \"top-k\", k = 2 }",
                "gamma = 0.5\nsync_every = 7",
            ),
            ("dsgd-top2", "dsgd", "{ kind = \"top-k\", k = 2 }", ""),
        ];
        let mut text = "rounds = 9\nseed = 1\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 10\n\
                        samples_per_agent = 20\nnoise_variance = 0.0\n[graph]\nkind = \"paper\"\n"
            .to_string();
        for (name, algorithm, compressor, keys) in experiments {
            text += &format!(
                "[[experiment]]\nname = \"{name}\"\nalgorithm = \"{algorithm}\"\n\
                 compressor = {compressor}\neta = 0.05\n{keys}\n"
            );
        }
        let plan = shared::config::Plan::resolve(shared::config::Config::parse(&text).unwrap());
        let inst = Instance::new(plan.unwrap()).unwrap();
        // (messages per round, rounds with messages, vectors, label, outside the analysis)
        let want = [
            (
                1.0,
                8,
                1,
                "1×1",
                Some("LEAD's analysis (Liu et al., ICLR 2021) assumes an unbiased"),
            ),
            (1.0, 8, 1, "1×1", None),
            (1.0, 9, 2, "1×2", None),
            (1.0 / 7.0, 1, 1, "1/7×1", None),
            (
                1.0,
                9,
                1,
                "1×1",
                Some("DSGD's analysis (Lian et al., NeurIPS 2017) assumes exact"),
            ),
        ];
        for (i, (rate, rounds, vectors, label, outside)) in want.into_iter().enumerate() {
            let progress = Progress::new(1.0, 9);
            let e = experiment_summary(&inst, i, &progress, Status::Ok, None, 0.0);
            let json = serde_json::to_string(&e).unwrap();
            let parsed: ExperimentSummary = serde_json::from_str(&json).unwrap();
            let name = &parsed.name;
            assert_eq!(parsed.messages_per_round, Some(rate), "{name}");
            assert_eq!(parsed.rounds_with_messages, Some(rounds), "{name}");
            assert_eq!(parsed.vectors_per_message, Some(vectors), "{name}");
            assert_eq!(parsed.traffic_label().as_deref(), Some(label), "{name}");
            assert_eq!(parsed.legend_label(), format!("{name} · {label}"));
            match (outside, &parsed.outside_theory) {
                (None, None) => {}
                (Some(start), Some(line)) => assert!(line.starts_with(start), "{name}: {line}"),
                (want, got) => panic!("{name}: outside the analysis {got:?}, expected {want:?}"),
            }
        }
    }

    fn searched() -> OptimumSummary {
        OptimumSummary {
            source: "search".into(),
            file: None,
            tolerance: 1e-10,
            stationary: true,
            starts: 12,
            converged: 12,
            ended: Some("fixed-count".into()),
            patience: None,
            search_seconds: Some(0.1),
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

    fn with_x_star(x: Vec<f64>) -> Summary {
        let mut s: Summary = serde_json::from_value(serde_json::json!({
            "cpsgd_version": "0", "partial": false, "engine": "in-process",
            "transport": "none", "config_source": "x", "agents": 2, "dim": x.len(),
            "rounds": 1, "seed": 1,
            "graph": { "kind": "ring", "edges": 1, "max_degree": 1,
                       "laplacian_lambda2": 2.0, "mixing_spectral_gap": 0.5 },
            "f_star": 0.5, "optimum_grad_norm": 0.0, "target_residual": 1.0,
            "wall_seconds": 0.0, "experiments": []
        }))
        .expect("a summary");
        s.x_star = x;
        s
    }

    #[test]
    fn a_large_x_star_goes_beside_the_summary_and_reads_back_to_the_bit() {
        let dir = std::env::temp_dir().join(format!("cpsgd-x-star-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let d = X_STAR_INLINE_MAX + 1;
        let x: Vec<f64> = (0..d)
            .map(|i| (i as f64 * 0.37).sin() * 10f64.powi(i as i32 % 40 - 20))
            .collect();
        write(&dir, &with_x_star(x.clone())).unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(SUMMARY_FILE)).unwrap())
                .unwrap();
        assert!(
            json.get("x_star").is_none(),
            "x* is not inline above the size"
        );
        assert_eq!(json["x_star_file"], X_STAR_FILE);
        let back = read(&dir).unwrap();
        assert_eq!(back.x_star.len(), d);
        assert!(
            back.x_star
                .iter()
                .zip(&x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        // what problem.x_star_file accepts
        let csv = std::fs::read_to_string(dir.join(X_STAR_FILE)).unwrap();
        assert_eq!(shared::problem::parse_x_star_csv(&csv, "x", d).unwrap(), x);
        // a damaged file is an error naming it
        std::fs::write(dir.join(X_STAR_FILE), "1,2\n").unwrap();
        let err = format!("{:#}", read(&dir).unwrap_err());
        assert!(err.contains(X_STAR_FILE), "{err}");
        // small x* stays inline, and no file is written for it
        std::fs::remove_file(dir.join(X_STAR_FILE)).unwrap();
        write(&dir, &with_x_star(vec![0.25, -1.5])).unwrap();
        assert!(!dir.join(X_STAR_FILE).exists());
        assert_eq!(read(&dir).unwrap().x_star, [0.25, -1.5]);
        // a summary does not point outside its folder
        let mut s = with_x_star(vec![1.0]);
        s.x_star_file = Some("../x.csv".into());
        std::fs::write(dir.join(SUMMARY_FILE), serde_json::to_string(&s).unwrap()).unwrap();
        assert!(format!("{:#}", read(&dir).unwrap_err()).contains("not a file name"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A summary of one experiment whose entry is `entry`.
    fn one_experiment(entry: serde_json::Value) -> String {
        let mut s = serde_json::to_value(with_x_star(vec![0.0])).unwrap();
        let mut e = serde_json::json!({
            "name": "a", "status": "ok", "rounds": 1, "rounds_completed": 1,
            "final_residual": 0.1, "min_residual": 0.1, "bits": 8, "wire_bytes": 48,
            "payload_bytes": 8, "message_bytes": 48, "message_bits": 8,
            "rounds_to_target": null, "bits_to_target": null,
            "wire_bytes_to_target": null, "wall_seconds": 0.0
        });
        e.as_object_mut()
            .unwrap()
            .extend(entry.as_object().unwrap().clone());
        s["experiments"] = serde_json::json!([e]);
        s.to_string()
    }

    #[test]
    fn an_experiment_records_its_algorithm_and_compressor_as_data() {
        let algorithm = Algorithm::SparqSgd {
            eta: shared::schedule::Schedule {
                scale: 0.05,
                power: -0.5,
            },
            gamma: shared::schedule::Schedule::constant(0.2),
            sync_every: 4,
        };
        let compressor = CompressorSpec::BBit { bits: 4 };
        let text = one_experiment(serde_json::json!({
            "algorithm": algorithm, "compressor": compressor,
            "label": label(&algorithm, &compressor),
        }));
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let e = &json["experiments"][0];
        assert_eq!(
            e["algorithm"],
            serde_json::json!({ "kind": "sparq-sgd", "eta": { "scale": 0.05, "power": -0.5 },
                                "gamma": { "scale": 0.2, "power": 0.0 }, "sync_every": 4 })
        );
        assert_eq!(
            e["compressor"],
            serde_json::json!({ "kind": "b-bit", "bits": 4 })
        );
        assert_eq!(e["label"], "sparq-sgd · 4-bit");
        let back = parse(&text).unwrap();
        assert_eq!(back.experiments[0].algorithm, algorithm);
        assert_eq!(back.experiments[0].compressor, compressor);
    }

    #[test]
    fn a_summary_with_labels_for_data_names_the_field_and_says_to_re_run() {
        let old = one_experiment(serde_json::json!({
            "algorithm": "cp-sgd", "compressor": "top-2"
        }));
        let err = parse(&old).unwrap_err().to_string();
        assert!(
            err.starts_with("experiments[0].algorithm = \"cp-sgd\" is a label"),
            "{err}"
        );
        assert!(err.contains("re-run the config"), "{err}");
        let old = one_experiment(serde_json::json!({
            "algorithm": { "kind": "dsgd", "eta": { "scale": 0.1 } }, "compressor": "identity",
            "label": "dsgd · identity"
        }));
        let err = parse(&old).unwrap_err().to_string();
        assert!(
            err.starts_with("experiments[0].compressor = \"identity\" is a label"),
            "{err}"
        );
        // anything else that is not a summary says so
        let err = parse("{\"experiments\": 3}").unwrap_err().to_string();
        assert!(err.starts_with("not a cpsgd summary"), "{err}");
    }

    #[test]
    fn remarks_say_what_a_reader_of_the_residuals_must_know() {
        assert!(words(&searched()).is_empty());
        let mut o = searched();
        (o.stationary_points, o.minima, o.f_worst) = (3, 2, Some(0.7));
        let w = words(&o);
        assert_eq!(w.len(), 1);
        assert!(w[0].starts_with("note: the objective has more than one minimum: 12 descents from 12 starts reached 2 distinct local minima, f from 0.500000 to 0.700000"), "{w:?}");
        // from three minima on, a warning that R_k depends on the chosen x*
        o.minima = MANY_MINIMA;
        let w = words(&o);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[1].starts_with("warning: 3 distinct local minima: R_k depends on the chosen x*"),
            "{w:?}"
        );
        // a search the clock ended: x* depends on the machine
        let mut o = searched();
        o.ended = Some("time-budget".into());
        let w = words(&o);
        assert!(w[0].starts_with("warning: the optimum search ran out of problem.optimum.time_budget_s after 12 starts"), "{w:?}");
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
