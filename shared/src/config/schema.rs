//! The config file's schema: what a config may say, with its defaults.

use super::error::ConfigError;
use super::syntax;
use crate::algorithm::AlgorithmKind;
use crate::compress::{CompressorSpec, WireFloat};
use crate::problem::Loss;
use crate::schedule::Schedule;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's experiment: its graph, problem and the five rows of its
/// parameter table. `configs/paper.toml` is this file.
pub const PAPER_CONFIG: &str = include_str!("../../../configs/paper.toml");

/// A number or a schedule `{ scale, power }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Param {
    /// A constant.
    Number(f64),
    /// `scale * k^power`.
    Schedule(Schedule),
}

/// Written by hand rather than `#[serde(untagged)]` so a wrong value says
/// what was expected (and an unknown schedule key is named), instead of
/// "data did not match any variant".
impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Param;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or a schedule { scale = …, power = … }")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Param, E> {
                Ok(Param::Number(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Param, E> {
                Ok(Param::Number(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Param, E> {
                Ok(Param::Number(v as f64))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Param, A::Error> {
                Schedule::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(Param::Schedule)
            }
        }
        d.deserialize_any(V)
    }
}

impl Param {
    /// As a schedule.
    pub fn schedule(self) -> Schedule {
        match self {
            Param::Number(v) => Schedule::constant(v),
            Param::Schedule(s) => s,
        }
    }
}

/// The whole config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Rounds per experiment.
    pub rounds: u64,
    /// Seed of every random stream.
    pub seed: u64,
    /// Float width on the wire.
    #[serde(default)]
    pub wire_float: WireFloat,
    /// Compute metrics (and stream iterates) every this many rounds.
    #[serde(default = "one")]
    pub log_every: u64,
    /// The problem.
    pub problem: ProblemConfig,
    /// The graph.
    pub graph: GraphConfig,
    /// Report settings.
    #[serde(default)]
    pub report: ReportConfig,
    /// Process-runtime settings.
    #[serde(default)]
    pub runtime: RuntimeConfig,
    /// The modelled network (none: links are the transport alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkConfig>,
    /// Stragglers and link outages (none: every agent and link as given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<DynamicsConfig>,
    /// The experiments, run one after another on the same data.
    #[serde(rename = "experiment", default)]
    pub experiments: Vec<ExperimentConfig>,
    /// Claims about the experiments, judged on every run.
    #[serde(rename = "claim", default, skip_serializing_if = "Vec::is_empty")]
    pub claims: Vec<super::claims::ClaimConfig>,
}

impl Config {
    /// Keeps the experiments `keep` accepts, and the claims about them
    /// ([`super::claims::retain_claims`]).
    pub fn retain_experiments(&mut self, keep: impl FnMut(&ExperimentConfig) -> bool) {
        self.experiments.retain(keep);
        let names: Vec<&str> = self.experiments.iter().map(|e| e.name.as_str()).collect();
        super::claims::retain_claims(&mut self.claims, &names);
    }
}

fn one() -> u64 {
    1
}

/// `[problem]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemConfig {
    /// The objective.
    pub kind: ProblemKind,
    /// Dimension `d` (default 10 for synthetic data; inferred from data files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dim: Option<u64>,
    /// Synthetic samples per agent `m` (default 200).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_per_agent: Option<u64>,
    /// Regularizer weight λ (default 0.001 for logistic, 0 for least squares).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// Regularizer shape α (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// Variance σ² of the Gaussian gradient noise (0: exact gradients).
    #[serde(default)]
    pub noise_variance: f64,
    /// Mean of the gradient noise (nonzero: biased gradients, Theorem 3).
    #[serde(default)]
    pub noise_mean: f64,
    /// The gradient oracle (default: gaussian).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleName>,
    /// Samples per minibatch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<u64>,
    /// One LIBSVM file per agent instead of synthetic data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_files: Option<Vec<String>>,
    /// CSV of initial points, one row per agent (default uniform on [0,1]^d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x0_file: Option<String>,
    /// CSV of `x*` (one row of d numbers): given, not searched for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_star_file: Option<String>,
    /// The optimum search: `{ tolerance, starts }`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum: Option<super::optimum::OptimumConfig>,
    /// `mlp`: the widths of its tanh layers (default `[32]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hidden: Option<Vec<u64>>,
    /// A classifier's classes (synthetic data; inferred from a data file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub classes: Option<u64>,
    /// One LIBSVM file of class labels, split over the agents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_file: Option<String>,
    /// How `data_file` (or the synthetic pool) is split (default iid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<super::learning::SplitConfig>,
    /// A LIBSVM file of held-out samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_file: Option<String>,
    /// The share of every agent's samples held out instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_fraction: Option<f64>,
}

/// `[graph]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphConfig {
    /// The graph family.
    pub kind: GraphKind,
    /// Number of agents (6 for `paper`; `rows * cols` for `torus`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agents: Option<u64>,
    /// Edge probability of `erdos-renyi`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p: Option<f64>,
    /// Connection radius of `geometric`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Rows of `torus`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<u64>,
    /// Columns of `torus`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cols: Option<u64>,
    /// Edge-list file of `edges`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Seed of random graphs (default: the top-level seed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Which edges of the graph are up in each round (default: all).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_varying: Option<TimeVaryingConfig>,
}

/// `[graph] time_varying`: a name, or `{ edge_probability = p }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum TimeVaryingConfig {
    /// A named rule.
    Named(TimeVaryingName),
    /// Each base edge up with this probability, drawn per round.
    Random {
        /// In `[0, 1]`.
        edge_probability: f64,
    },
}

/// The named rules of `[graph] time_varying`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeVaryingName {
    /// Round `k`: agent `i` talks to `i XOR 2^(k mod log2 n)` only.
    OnePeerHypercube,
    /// Round `k`: a random maximal matching of the base graph.
    RandomMatching,
}

/// By hand, like [`Param`], so a wrong value says what was expected and an
/// unknown table key is named.
impl<'de> Deserialize<'de> for TimeVaryingConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Random {
            edge_probability: f64,
        }
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = TimeVaryingConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(
                    "\"one-peer-hypercube\", \"random-matching\" or { edge_probability = … }",
                )
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<TimeVaryingConfig, E> {
                TimeVaryingName::deserialize(serde::de::value::StrDeserializer::<E>::new(v))
                    .map(TimeVaryingConfig::Named)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<TimeVaryingConfig, A::Error> {
                Random::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(|r| {
                    TimeVaryingConfig::Random {
                        edge_probability: r.edge_probability,
                    }
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// `[dynamics]`: slow agents and links that go down.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsConfig {
    /// Slow agents.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub straggler: Vec<StragglerConfig>,
    /// Outages of single edges.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub link_down: Vec<LinkDownConfig>,
}

/// `[[dynamics.straggler]]`: an agent whose computation is slower.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StragglerConfig {
    /// The agent.
    pub agent: u64,
    /// Its computation per round takes this many times longer (at least 1).
    #[serde(default = "unit")]
    pub slowdown: f64,
    /// A random delay added to each of its rounds, µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_us: Option<DelayConfig>,
}

fn unit() -> f64 {
    1.0
}

/// A straggler's added delay per round, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DelayConfig {
    /// The same delay every round.
    Constant {
        /// µs.
        value: f64,
    },
    /// Uniform in `[min, max)`.
    Uniform {
        /// µs.
        min: f64,
        /// µs.
        max: f64,
    },
    /// Exponential with this mean.
    Exponential {
        /// µs.
        mean: f64,
    },
}

/// `[[dynamics.link_down]]`: an edge that is down in some rounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDownConfig {
    /// The edge's two agents.
    pub between: [u64; 2],
    /// Down in rounds `[from, to)` (default: the whole run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<[u64; 2]>,
    /// Down only every this many rounds of that window, from its first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<u64>,
}

/// `[report]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportConfig {
    /// Residual target of the "rounds / bits to reach" columns.
    #[serde(default = "default_target")]
    pub target_residual: Target,
    /// Another goal of those columns instead: `{ test_accuracy = 0.9 }`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<super::learning::GoalConfig>,
    /// Repeats: every experiment runs for seeds `seed .. seed + seeds`
    /// (absent: once, for `seed`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds: Option<u64>,
}

/// A residual target: `R_k` below a number, or below a fraction of the
/// initial residual `r_0` (`{ relative = 1e-2 }`), which fits any scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Target {
    /// `R_k < value`.
    Absolute(f64),
    /// `R_k < relative · r_0`.
    Relative {
        /// The fraction of `r_0`.
        relative: f64,
    },
}

impl Target {
    /// The target as a residual, given the initial residual `r_0`.
    pub fn resolve(self, r0: f64) -> f64 {
        match self {
            Target::Absolute(v) => v,
            Target::Relative { relative } => relative * r0,
        }
    }

    /// The fraction of `r_0`, for a relative target.
    pub fn relative(self) -> Option<f64> {
        match self {
            Target::Absolute(_) => None,
            Target::Relative { relative } => Some(relative),
        }
    }
}

// by hand, so a wrong value gets an error that says what is accepted
impl<'de> Deserialize<'de> for Target {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Target;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or a table `{ relative = fraction of r_0 }`")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Target, E> {
                Ok(Target::Absolute(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Target, E> {
                Ok(Target::Absolute(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Target, E> {
                Ok(Target::Absolute(v as f64))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut m: A) -> Result<Target, A::Error> {
                let mut relative = None;
                while let Some(k) = m.next_key::<String>()? {
                    if k != "relative" {
                        return Err(serde::de::Error::unknown_field(&k, &["relative"]));
                    }
                    relative = Some(m.next_value::<f64>()?);
                }
                relative
                    .map(|relative| Target::Relative { relative })
                    .ok_or_else(|| serde::de::Error::missing_field("relative"))
            }
        }
        d.deserialize_any(V)
    }
}

fn default_target() -> Target {
    Target::Absolute(1.0)
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            target_residual: default_target(),
            target: None,
            seeds: None,
        }
    }
}

/// `[network]`: bandwidth, latency and jitter of every link, the medium,
/// and the in-process engine's computation time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// One-way propagation delay of every message, µs.
    #[serde(default)]
    pub latency_us: f64,
    /// Per link and direction, 10^6 bit/s.
    pub bandwidth_mbps: f64,
    /// Extra delay per message, uniform in `[0, jitter_us)`, µs.
    #[serde(default)]
    pub jitter_us: f64,
    /// How an agent's copies share the medium.
    #[serde(default)]
    pub medium: crate::links::Medium,
    /// The in-process engine's computation time: measured (the default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compute: Option<ComputeName>,
    /// A fixed computation time per round instead, µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compute_us: Option<f64>,
    /// Overrides for single edges.
    #[serde(rename = "link", default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<LinkConfig>,
}

/// `[network] compute`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ComputeName {
    /// The agents' measured computation time.
    Measured,
}

/// `[[network.link]]`: one edge's own link figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// The edge's two agents.
    pub between: [u64; 2],
    /// Only the direction `between[0] → between[1]` (default: both).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub directed: bool,
    /// 10^6 bit/s (default: the network's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_mbps: Option<f64>,
    /// µs (default: the network's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_us: Option<f64>,
    /// µs (default: the network's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_us: Option<f64>,
}

/// `[runtime]`: how agent processes wait and when they give up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeConfig {
    /// How an agent waits for its neighbours.
    #[serde(default)]
    pub wait: WaitKind,
    /// Spin budget of `spin-then-block`, µs.
    #[serde(default = "default_spin_us")]
    pub spin_us: u64,
    /// Deadline of one wait for neighbours, ms (default: 5 s plus four
    /// times the slowest round seen).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub round_timeout_ms: Option<u64>,
    /// Deadline of the start-up barrier, ms.
    #[serde(default = "default_startup_ms")]
    pub startup_timeout_ms: u64,
}

fn default_spin_us() -> u64 {
    200
}
fn default_startup_ms() -> u64 {
    60_000
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            wait: WaitKind::default(),
            spin_us: default_spin_us(),
            round_timeout_ms: None,
            startup_timeout_ms: default_startup_ms(),
        }
    }
}

/// `[runtime] wait`: how an agent waits for its neighbours' messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitKind {
    /// Block in the transport's wait (iceoryx2: a WaitSet).
    Block,
    /// Poll, yielding the core between polls.
    Spin,
    /// Poll for an adaptive budget of up to `spin_us`, then block.
    #[default]
    SpinThenBlock,
}

impl WaitKind {
    /// Its name in a config.
    pub const fn name(self) -> &'static str {
        match self {
            WaitKind::Block => "block",
            WaitKind::Spin => "spin",
            WaitKind::SpinThenBlock => "spin-then-block",
        }
    }
}

/// `[problem] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProblemKind {
    /// Logistic regression with the nonconvex regularizer (the paper's).
    LogisticNonconvex,
    /// Least squares (satisfies P–Ł).
    LeastSquares,
    /// `½ ‖x − c_i‖²`: O(d) gradients, for measuring transports.
    Quadratic,
    /// Softmax regression over `classes`.
    Softmax,
    /// tanh layers of `hidden` widths and a softmax output.
    Mlp,
}

impl ProblemKind {
    /// Its name in a config.
    pub const fn name(self) -> &'static str {
        match self {
            ProblemKind::LogisticNonconvex => "logistic-nonconvex",
            ProblemKind::LeastSquares => "least-squares",
            ProblemKind::Quadratic => "quadratic",
            ProblemKind::Softmax => "softmax",
            ProblemKind::Mlp => "mlp",
        }
    }

    /// Its per-sample loss.
    pub const fn loss(self) -> Loss {
        match self {
            ProblemKind::LogisticNonconvex => Loss::Logistic,
            ProblemKind::LeastSquares => Loss::Squared,
            ProblemKind::Quadratic => Loss::Quadratic,
            ProblemKind::Softmax => Loss::Softmax,
            ProblemKind::Mlp => Loss::Mlp,
        }
    }
}

/// `[problem] oracle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OracleName {
    /// The exact local gradient plus Gaussian noise.
    Gaussian,
    /// A minibatch of `batch_size` samples, plus the noise.
    Minibatch,
}

/// `[graph] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GraphKind {
    /// The paper's 6-agent graph.
    Paper,
    /// A cycle of `agents`.
    Ring,
    /// A path of `agents`.
    Path,
    /// A star of `agents`, agent 0 the centre.
    Star,
    /// Every pair of `agents` joined.
    Complete,
    /// A `rows × cols` torus.
    Torus,
    /// G(`agents`, `p`).
    ErdosRenyi,
    /// `agents` uniform points, joined within `radius`.
    Geometric,
    /// An edge list `file`.
    Edges,
    /// `agents` a power of two, `i ~ i XOR 2^j`.
    Hypercube,
}

impl GraphKind {
    /// Its name in a config.
    pub fn name(self) -> &'static str {
        match self {
            GraphKind::Paper => "paper",
            GraphKind::Ring => "ring",
            GraphKind::Path => "path",
            GraphKind::Star => "star",
            GraphKind::Complete => "complete",
            GraphKind::Torus => "torus",
            GraphKind::ErdosRenyi => "erdos-renyi",
            GraphKind::Geometric => "geometric",
            GraphKind::Edges => "edges",
            GraphKind::Hypercube => "hypercube",
        }
    }
}

/// One `[[experiment]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Name: letters, digits, `.`, `_`, `-`; unique.
    pub name: String,
    /// The algorithm.
    pub algorithm: AlgorithmKind,
    /// Compressor (required by `cp-sgd` and `choco-sgd`; default identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compressor: Option<CompressorSpec>,
    /// Step size η.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eta: Option<Param>,
    /// γ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<Param>,
    /// ω.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega: Option<Param>,
    /// α_x (CP-SGD, C-GT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_x: Option<Param>,
    /// α (LEAD).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Param>,
    /// γ_x (C-GT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_x: Option<Param>,
    /// γ_y (C-GT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_y: Option<Param>,
    /// α_y (C-GT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_y: Option<Param>,
    /// Rounds per synchronization `H` (SPARQ-SGD).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sync_every: Option<u64>,
    /// Skip a message whose difference has squared norm at most this
    /// (CP-SGD, Choco-SGD, SPARQ-SGD).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger: Option<Param>,
}

impl ExperimentConfig {
    /// Every algorithm parameter of the file format by its key, as given:
    /// the one list the config's registry (`algorithms.rs`) reads from.
    pub(super) fn params(&self) -> [(&'static str, Option<Param>); 8] {
        [
            ("eta", self.eta),
            ("gamma", self.gamma),
            ("omega", self.omega),
            ("alpha_x", self.alpha_x),
            ("alpha", self.alpha),
            ("gamma_x", self.gamma_x),
            ("gamma_y", self.gamma_y),
            ("alpha_y", self.alpha_y),
        ]
    }
}

impl Config {
    /// Parses TOML text; an error names the exact key.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        syntax::parse(text)
    }

    /// Reads a config from a TOML tree (a sweep's point); an error names
    /// the exact key.
    pub fn from_value(tree: toml::Value) -> Result<Self, ConfigError> {
        syntax::from_value(tree)
    }

    /// The embedded paper config.
    pub fn paper() -> Self {
        Self::parse(PAPER_CONFIG).expect("the embedded config parses")
    }

    /// TOML text of this config.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serializes")
    }

    /// Makes every relative file path absolute against `base`.
    pub fn absolutize_paths(&mut self, base: &Path) {
        let fix = |s: &mut String| {
            let p = Path::new(s.as_str());
            if p.is_relative() {
                *s = base.join(p).to_string_lossy().into_owned();
            }
        };
        if let Some(files) = &mut self.problem.data_files {
            files.iter_mut().for_each(fix);
        }
        if let Some(f) = &mut self.problem.x0_file {
            fix(f);
        }
        if let Some(f) = &mut self.problem.data_file {
            fix(f);
        }
        if let Some(f) = &mut self.problem.test_file {
            fix(f);
        }
        if let Some(f) = &mut self.problem.x_star_file {
            fix(f);
        }
        if let Some(f) = &mut self.graph.file {
            fix(f);
        }
    }
}
