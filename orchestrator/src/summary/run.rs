//! The whole file: the run's own fields and how it ended.

use super::claims::Claim;
use super::experiment::ExperimentSummary;
use super::fields::{nan, nan_as_null, transport_name};
use super::optimum::OptimumSummary;
use super::seeds::SeedRun;
use super::status::Engine;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
    pub transport: Option<node::protocol::TransportKind>,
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
