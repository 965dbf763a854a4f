//! The TOML config: its schema, validation, and the resolved [`Plan`].
//!
//! Parsing uses serde with `deny_unknown_fields`, so a misspelt key is an
//! error naming it. [`Plan::resolve`] then checks every value and every
//! input file before anything runs; each error names the key or file.

use crate::algorithm::{AlgorithmKind, ExperimentSpec, Params};
use crate::compress::{CompressorSpec, WireFloat};
use crate::graph::{Graph, GraphError};
use crate::problem::{
    DataError, LocalProblem, Loss, OracleKind, Problem, parse_libsvm, parse_x0_csv,
};
use crate::rng::{self, Purpose};
use crate::schedule::Schedule;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use thiserror::Error;

/// The paper's experiment: its graph, problem and the five rows of its
/// parameter table. `configs/paper.toml` is this file.
pub const PAPER_CONFIG: &str = include_str!("../../../configs/paper.toml");

/// A config that cannot be used. Each message names the key or file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// Not valid TOML, an unknown key, or a value of the wrong type; the
    /// message carries the line and the key.
    #[error("{0}")]
    Syntax(String),
    /// A value out of range or inconsistent with another.
    #[error("{key}: {message}")]
    Invalid { key: String, message: String },
    /// The graph cannot be used.
    // Not `#[from]`: that would also make the inner error the `source`, and
    // a report of the whole chain (`{:#}`) would print its message twice.
    #[error("graph: {0}")]
    Graph(GraphError),
    /// An input file's content is wrong.
    #[error("{0}")]
    Data(DataError),
    /// An input file cannot be read.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl From<GraphError> for ConfigError {
    fn from(e: GraphError) -> Self {
        ConfigError::Graph(e)
    }
}

impl From<DataError> for ConfigError {
    fn from(e: DataError) -> Self {
        ConfigError::Data(e)
    }
}

fn invalid(key: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}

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
    /// The experiments, run one after another on the same data.
    #[serde(rename = "experiment", default)]
    pub experiments: Vec<ExperimentConfig>,
}

fn one() -> u64 {
    1
}

/// `[problem]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemConfig {
    /// `logistic-nonconvex` or `least-squares`.
    pub kind: String,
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
    /// `gaussian` (default) or `minibatch`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<String>,
    /// Samples per minibatch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<u64>,
    /// One LIBSVM file per agent instead of synthetic data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_files: Option<Vec<String>>,
    /// CSV of initial points, one row per agent (default uniform on [0,1]^d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x0_file: Option<String>,
    /// `‖∇f(x*)‖` the optimum search must reach (default 1e-10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum_tolerance: Option<f64>,
}

/// `[graph]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphConfig {
    /// `paper`, `ring`, `path`, `star`, `complete`, `torus`, `erdos-renyi`,
    /// `geometric` or `edges`.
    pub kind: String,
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
}

/// `[report]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportConfig {
    /// Residual target of the "rounds / bits to reach" columns.
    #[serde(default = "default_target")]
    pub target_residual: f64,
}

fn default_target() -> f64 {
    1.0
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            target_residual: default_target(),
        }
    }
}

/// `[runtime]`: how agent processes wait and when they give up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeConfig {
    /// `block`, `spin` or `spin-then-block`.
    #[serde(default = "default_wait")]
    pub wait: String,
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

fn default_wait() -> String {
    "spin-then-block".into()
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
            wait: default_wait(),
            spin_us: default_spin_us(),
            round_timeout_ms: None,
            startup_timeout_ms: default_startup_ms(),
        }
    }
}

/// Wait strategies of `[runtime] wait`.
pub const WAIT_STRATEGIES: [&str; 3] = ["block", "spin", "spin-then-block"];

/// One `[[experiment]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Name: letters, digits, `.`, `_`, `-`; unique.
    pub name: String,
    /// `cp-sgd`, `pd-sgd`, `dsgd` or `choco-sgd`.
    pub algorithm: String,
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
    /// α_x.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_x: Option<Param>,
}

impl Config {
    /// Parses TOML text.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| syntax_error(text, &e))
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
        if let Some(f) = &mut self.graph.file {
            fix(f);
        }
    }
}

/// One line naming the key (as far as the text shows it), the line and
/// the column, and what is wrong: `experiment[1].compressor: line 12,
/// column 39: unknown field `z`, expected one of …`. The TOML crate's own
/// message quotes the source over several lines; a config error is one line.
fn syntax_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let message = e
        .message()
        .trim()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let Some(span) = e.span() else {
        return ConfigError::Syntax(message);
    };
    let mut at = span.start.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = before.matches('\n').count() + 1;
    let column = before[line_start..].chars().count() + 1;
    let place = format!("line {line}, column {column}");
    ConfigError::Syntax(match key_at(text, line_start) {
        Some(key) => format!("{key}: {place}: {message}"),
        None => format!("{place}: {message}"),
    })
}

/// The dotted key of the line starting at byte `line_start`, from the
/// table headers above it and the key before its `=`: `problem.dim`,
/// `experiment[2].eta`. A best effort for messages only (multi-line
/// strings and arrays can mislead it; the line and column are exact).
fn key_at(text: &str, line_start: usize) -> Option<String> {
    // `[name]` / `[[name]]` with a plain (dotted, maybe quoted) key
    fn header(line: &str) -> Option<(&str, bool)> {
        let l = line.split('#').next().unwrap_or("").trim();
        let (inner, array) = if let Some(r) = l.strip_prefix("[[") {
            (r.strip_suffix("]]")?, true)
        } else {
            (l.strip_prefix('[')?.strip_suffix(']')?, false)
        };
        let inner = inner.trim();
        let plain = !inner.is_empty()
            && inner
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.\" ".contains(c));
        plain.then_some((inner, array))
    }
    fn plain_key(k: &str) -> Option<&str> {
        let k = k.trim();
        let ok = !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.\"".contains(c));
        ok.then_some(k)
    }
    let mut table: Option<String> = None;
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut enter = |line: &str, table: &mut Option<String>| {
        if let Some((name, array)) = header(line) {
            let name = name.replace(' ', "");
            *table = Some(if array {
                let i = match counts.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, c)) => {
                        *c += 1;
                        *c - 1
                    }
                    None => {
                        counts.push((name.clone(), 1));
                        0
                    }
                };
                format!("{name}[{i}]")
            } else {
                name
            });
            true
        } else {
            false
        }
    };
    for line in text[..line_start].lines() {
        enter(line, &mut table);
    }
    let current = text[line_start..].lines().next().unwrap_or("");
    if enter(current, &mut table) {
        return table;
    }
    if current.trim_start().starts_with('[') {
        // a header that does not parse belongs to no table
        return None;
    }
    let key = current.split_once('=').and_then(|(k, _)| plain_key(k));
    match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (Some(t), None) => Some(t),
        (None, k) => k.map(str::to_string),
    }
}

/// Where agents' data come from.
#[derive(Debug, Clone, PartialEq)]
pub enum DataSource {
    /// Generated from the data stream of each agent.
    Synthetic {
        /// Samples per agent.
        samples: usize,
    },
    /// Parsed from files (one per agent), kept in memory.
    Files(Vec<Arc<LocalProblem>>),
}

/// Where the initial points come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialPoints {
    /// Uniform on `[0,1]^d`, from each agent's stream.
    UnitCube,
    /// Parsed from a CSV file.
    File(Vec<Vec<f64>>),
}

/// The resolved problem.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemSpec {
    /// Loss.
    pub loss: Loss,
    /// λ.
    pub lambda: f64,
    /// α.
    pub alpha: f64,
    /// `d`.
    pub dim: usize,
    /// Data.
    pub data: DataSource,
    /// Initial points.
    pub x0: InitialPoints,
    /// Oracle.
    pub oracle: OracleKind,
    /// Tolerance of the optimum search.
    pub optimum_tolerance: f64,
}

/// A validated config, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The config as resolved (absolute paths, overrides applied).
    pub config: Config,
    /// The graph.
    pub graph: Graph,
    /// The problem.
    pub problem: ProblemSpec,
    /// The experiments.
    pub experiments: Vec<ExperimentSpec>,
    /// `[runtime] wait`.
    pub wait: String,
}

fn read(path: &str) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
        // a name with a newline in it must not break the one-line message
        path: if path.chars().any(char::is_control) {
            format!("{path:?}")
        } else {
            path.to_string()
        },
        message: e.to_string(),
    })
}

fn positive(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be a positive number, got {v}")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(
            key,
            format!("must be a non-negative number, got {v}"),
        ))
    }
}

fn resolve_graph(g: &GraphConfig, seed: u64) -> Result<Graph, ConfigError> {
    let kinds = [
        "paper",
        "ring",
        "path",
        "star",
        "complete",
        "torus",
        "erdos-renyi",
        "geometric",
        "edges",
    ];
    let kind = g.kind.as_str();
    if !kinds.contains(&kind) {
        return Err(invalid(
            "graph.kind",
            format!(
                "unknown graph {kind:?}; expected one of {}",
                kinds.join(", ")
            ),
        ));
    }
    let only = |key: &str, present: bool, kinds: &[&str]| -> Result<(), ConfigError> {
        if present && !kinds.contains(&kind) {
            Err(invalid(
                format!("graph.{key}"),
                format!("not a parameter of graph {kind:?}"),
            ))
        } else {
            Ok(())
        }
    };
    only("p", g.p.is_some(), &["erdos-renyi"])?;
    only("radius", g.radius.is_some(), &["geometric"])?;
    only("rows", g.rows.is_some(), &["torus"])?;
    only("cols", g.cols.is_some(), &["torus"])?;
    only("file", g.file.is_some(), &["edges"])?;
    only("seed", g.seed.is_some(), &["erdos-renyi", "geometric"])?;
    let agents = |need: bool| -> Result<usize, ConfigError> {
        match g.agents {
            Some(n) if n < 2 => Err(invalid(
                "graph.agents",
                format!("decentralized optimization needs at least 2 agents, got {n}"),
            )),
            Some(n) if n > 4096 => Err(invalid(
                "graph.agents",
                format!("at most 4096 agents, got {n}"),
            )),
            Some(n) => Ok(n as usize),
            None if need => Err(invalid(
                "graph.agents",
                format!("required by graph {kind:?}"),
            )),
            None => Ok(0),
        }
    };
    let gseed = g.seed.unwrap_or(seed);
    let graph = match kind {
        "paper" => {
            if let Some(n) = g.agents
                && n != 6
            {
                return Err(invalid(
                    "graph.agents",
                    format!("the paper graph has 6 agents, got {n}"),
                ));
            }
            Graph::paper()
        }
        "ring" => Graph::ring(agents(true)?)?,
        "path" => Graph::path(agents(true)?)?,
        "star" => Graph::star(agents(true)?)?,
        "complete" => Graph::complete(agents(true)?)?,
        "torus" => {
            let rows = g
                .rows
                .ok_or_else(|| invalid("graph.rows", "required by graph \"torus\""))?;
            let cols = g
                .cols
                .ok_or_else(|| invalid("graph.cols", "required by graph \"torus\""))?;
            let count = rows.saturating_mul(cols);
            if let Some(n) = g.agents
                && n != count
            {
                return Err(invalid(
                    "graph.agents",
                    format!("torus {rows} x {cols} has {count} agents, got {n}"),
                ));
            }
            if count > 4096 {
                return Err(invalid(
                    "graph.rows",
                    format!("at most 4096 agents, got {rows} x {cols}"),
                ));
            }
            Graph::torus(rows as usize, cols as usize)?
        }
        "erdos-renyi" => {
            let p =
                g.p.ok_or_else(|| invalid("graph.p", "required by graph \"erdos-renyi\""))?;
            if !(p > 0.0 && p <= 1.0) {
                return Err(invalid("graph.p", format!("must be in (0, 1], got {p}")));
            }
            Graph::erdos_renyi(agents(true)?, p, gseed)?
        }
        "geometric" => {
            let r = g
                .radius
                .ok_or_else(|| invalid("graph.radius", "required by graph \"geometric\""))?;
            Graph::geometric(agents(true)?, positive("graph.radius", r)?, gseed)?
        }
        "edges" => {
            let f = g
                .file
                .as_deref()
                .ok_or_else(|| invalid("graph.file", "required by graph \"edges\""))?;
            let text = read(f)?;
            Graph::parse_edge_list(agents(true)?, &text, f)?
        }
        _ => unreachable!("checked above"),
    };
    Ok(graph)
}

fn resolve_experiment(
    i: usize,
    e: &ExperimentConfig,
    dim: usize,
) -> Result<ExperimentSpec, ConfigError> {
    let key = |field: &str| format!("experiment[{i}].{field}");
    let ctx = |err: ConfigError| match err {
        ConfigError::Invalid { key, message } => ConfigError::Invalid {
            key,
            message: format!("{message} (in experiment {:?})", e.name),
        },
        other => other,
    };
    let name_ok = !e.name.is_empty()
        && e.name != "."
        && e.name != ".."
        && e.name.len() <= 100
        && e.name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c));
    if !name_ok {
        return Err(invalid(
            key("name"),
            format!(
                "{:?} is not a usable name: use 1-100 letters, digits, '.', '_' or '-'",
                e.name
            ),
        ));
    }
    let kind = AlgorithmKind::from_name(&e.algorithm).ok_or_else(|| {
        ctx(invalid(
            key("algorithm"),
            format!(
                "unknown algorithm {:?}; expected one of {}",
                e.algorithm,
                AlgorithmKind::NAMES.join(", ")
            ),
        ))
    })?;
    let (needs, optional_compressor): (&[&str], bool) = match kind {
        AlgorithmKind::CpSgd => (&["eta", "gamma", "omega", "alpha_x"], false),
        AlgorithmKind::PdSgd => (&["eta", "gamma", "omega"], true),
        AlgorithmKind::Dsgd => (&["eta"], true),
        AlgorithmKind::ChocoSgd => (&["eta", "gamma"], false),
    };
    let param = |field: &str, v: Option<Param>| -> Result<Option<Schedule>, ConfigError> {
        let wanted = needs.contains(&field);
        match (v, wanted) {
            (None, true) => Err(ctx(invalid(
                key(field),
                format!("required by {}", kind.name()),
            ))),
            (Some(_), false) => Err(ctx(invalid(
                key(field),
                format!("not a parameter of {}", kind.name()),
            ))),
            (None, false) => Ok(None),
            (Some(p), true) => {
                let s = p.schedule();
                if !(s.scale.is_finite() && s.scale > 0.0) {
                    return Err(ctx(invalid(
                        key(field),
                        format!("must be positive, got {}", s.scale),
                    )));
                }
                if !s.power.is_finite() || s.power.abs() > 10.0 {
                    return Err(ctx(invalid(
                        key(field),
                        format!(
                            "power must be a finite number in [-10, 10], got {}",
                            s.power
                        ),
                    )));
                }
                Ok(Some(s))
            }
        }
    };
    let eta = param("eta", e.eta)?.expect("every algorithm needs eta");
    let gamma = param("gamma", e.gamma)?;
    let omega = param("omega", e.omega)?;
    let alpha_x = param("alpha_x", e.alpha_x)?;
    if let Some(a) = alpha_x
        && a.is_constant()
        && a.scale > 1.0
    {
        return Err(ctx(invalid(
            key("alpha_x"),
            format!("must be in (0, 1], got {}", a.scale),
        )));
    }
    let compressor = match &e.compressor {
        Some(c) => {
            c.validate(dim)
                .map_err(|m| ctx(invalid(key("compressor"), m)))?;
            c.clone()
        }
        None if optional_compressor => CompressorSpec::identity(),
        None => {
            return Err(ctx(invalid(
                key("compressor"),
                format!("required by {}", kind.name()),
            )));
        }
    };
    Ok(ExperimentSpec {
        name: e.name.clone(),
        kind,
        compressor,
        params: Params {
            eta,
            gamma,
            omega,
            alpha_x,
        },
    })
}

impl Plan {
    /// Validates `config` (paths already absolute) and reads every input
    /// file it names.
    pub fn resolve(config: Config) -> Result<Self, ConfigError> {
        let c = &config;
        if c.rounds == 0 {
            return Err(invalid("rounds", "must be at least 1"));
        }
        if c.rounds > 1_000_000_000 {
            return Err(invalid("rounds", format!("at most 1e9, got {}", c.rounds)));
        }
        if c.log_every == 0 {
            return Err(invalid("log_every", "must be at least 1"));
        }
        positive("report.target_residual", c.report.target_residual)?;
        if !WAIT_STRATEGIES.contains(&c.runtime.wait.as_str()) {
            return Err(invalid(
                "runtime.wait",
                format!(
                    "unknown wait strategy {:?}; expected one of {}",
                    c.runtime.wait,
                    WAIT_STRATEGIES.join(", ")
                ),
            ));
        }
        if c.runtime.round_timeout_ms == Some(0) {
            return Err(invalid("runtime.round_timeout_ms", "must be at least 1"));
        }
        if c.runtime.startup_timeout_ms == 0 {
            return Err(invalid("runtime.startup_timeout_ms", "must be at least 1"));
        }
        let graph = resolve_graph(&c.graph, c.seed)?;
        let n = graph.len();
        let p = &c.problem;
        let loss = match p.kind.as_str() {
            "logistic-nonconvex" => Loss::Logistic,
            "least-squares" => Loss::Squared,
            "quadratic" => Loss::Quadratic,
            other => {
                return Err(invalid(
                    "problem.kind",
                    format!(
                        "unknown problem {other:?}; expected logistic-nonconvex or least-squares"
                    ),
                ));
            }
        };
        let lambda = non_negative(
            "problem.lambda",
            p.lambda
                .unwrap_or(if loss == Loss::Logistic { 0.001 } else { 0.0 }),
        )?;
        let alpha = positive("problem.alpha", p.alpha.unwrap_or(1.0))?;
        let variance = non_negative("problem.noise_variance", p.noise_variance)?;
        if !p.noise_mean.is_finite() {
            return Err(invalid(
                "problem.noise_mean",
                format!("must be finite, got {}", p.noise_mean),
            ));
        }
        let tolerance = positive(
            "problem.optimum_tolerance",
            p.optimum_tolerance.unwrap_or(1e-10),
        )?;
        if let Some(d) = p.dim
            && !(1..=100_000_000).contains(&d)
        {
            return Err(invalid(
                "problem.dim",
                format!("must be in 1..=1e8, got {d}"),
            ));
        }
        if loss == Loss::Quadratic {
            if p.data_files.is_some() {
                return Err(invalid(
                    "problem.data_files",
                    "not used by problem \"quadratic\"",
                ));
            }
            if p.samples_per_agent.is_some() {
                return Err(invalid(
                    "problem.samples_per_agent",
                    "not used by problem \"quadratic\"",
                ));
            }
            if p.oracle.as_deref() == Some("minibatch") {
                return Err(invalid(
                    "problem.oracle",
                    "problem \"quadratic\" has no samples to batch",
                ));
            }
        }
        let (data, dim, min_samples) = match &p.data_files {
            Some(files) => {
                if p.samples_per_agent.is_some() {
                    return Err(invalid(
                        "problem.samples_per_agent",
                        "not used with problem.data_files",
                    ));
                }
                if files.len() != n {
                    return Err(invalid(
                        "problem.data_files",
                        format!(
                            "{} files for {n} agents; give one file per agent",
                            files.len()
                        ),
                    ));
                }
                let dim = p.dim.map(|d| d as usize);
                let mut parsed = Vec::with_capacity(n);
                for f in files {
                    parsed.push((f, parse_libsvm(&read(f)?, f, dim, loss)?));
                }
                let d = match dim {
                    Some(d) => d,
                    None => {
                        let (f0, first) = &parsed[0];
                        for (f, data) in &parsed[1..] {
                            if data.max_index != first.max_index {
                                return Err(ConfigError::Data(DataError::Shape {
                                    file: f.to_string(),
                                    reason: format!(
                                        "{} features, but {f0} has {}; set problem.dim if the files are sparse",
                                        data.max_index, first.max_index
                                    ),
                                }));
                            }
                        }
                        first.max_index
                    }
                };
                let min_m = parsed
                    .iter()
                    .map(|(_, x)| x.targets.len())
                    .min()
                    .unwrap_or(0);
                let locals = parsed
                    .into_iter()
                    .map(|(_, x)| {
                        Arc::new(LocalProblem::new(
                            loss, lambda, alpha, d, x.features, x.targets,
                        ))
                    })
                    .collect();
                (DataSource::Files(locals), d, min_m)
            }
            None => {
                let m = p.samples_per_agent.unwrap_or(200);
                if m == 0 {
                    return Err(invalid("problem.samples_per_agent", "must be at least 1"));
                }
                let d = p.dim.unwrap_or(10);
                if m.saturating_mul(d) > 1 << 31 {
                    return Err(invalid(
                        "problem.samples_per_agent",
                        format!("{m} samples x {d} dimensions per agent is too large"),
                    ));
                }
                (
                    DataSource::Synthetic {
                        samples: m as usize,
                    },
                    d as usize,
                    m as usize,
                )
            }
        };
        let oracle = match p.oracle.as_deref().unwrap_or("gaussian") {
            "gaussian" => {
                if p.batch_size.is_some() {
                    return Err(invalid(
                        "problem.batch_size",
                        "only used with oracle = \"minibatch\"",
                    ));
                }
                OracleKind::Gaussian {
                    variance,
                    mean: p.noise_mean,
                }
            }
            "minibatch" => {
                let b = p.batch_size.ok_or_else(|| {
                    invalid("problem.batch_size", "required by oracle = \"minibatch\"")
                })?;
                if b == 0 || b as usize > min_samples {
                    return Err(invalid(
                        "problem.batch_size",
                        format!("must be in 1..={min_samples} (samples per agent), got {b}"),
                    ));
                }
                OracleKind::Minibatch {
                    batch: b as usize,
                    variance,
                    mean: p.noise_mean,
                }
            }
            other => {
                return Err(invalid(
                    "problem.oracle",
                    format!("unknown oracle {other:?}; expected gaussian or minibatch"),
                ));
            }
        };
        let x0 = match &p.x0_file {
            Some(f) => InitialPoints::File(parse_x0_csv(&read(f)?, f, n, dim)?),
            None => InitialPoints::UnitCube,
        };
        if c.experiments.is_empty() {
            return Err(invalid("experiment", "the config has no [[experiment]]"));
        }
        let mut experiments = Vec::with_capacity(c.experiments.len());
        for (i, e) in c.experiments.iter().enumerate() {
            let spec = resolve_experiment(i, e, dim)?;
            if experiments
                .iter()
                .any(|x: &ExperimentSpec| x.name == spec.name)
            {
                return Err(invalid(
                    format!("experiment[{i}].name"),
                    format!("duplicate name {:?}", spec.name),
                ));
            }
            experiments.push(spec);
        }
        let wait = c.runtime.wait.clone();
        Ok(Self {
            problem: ProblemSpec {
                loss,
                lambda,
                alpha,
                dim,
                data,
                x0,
                oracle,
                optimum_tolerance: tolerance,
            },
            graph,
            experiments,
            wait,
            config,
        })
    }

    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.graph.len()
    }

    /// Rounds per experiment.
    pub fn rounds(&self) -> u64 {
        self.config.rounds
    }

    /// The objective of `agent`: parsed, or generated from its data stream.
    pub fn local_problem(&self, agent: usize) -> Arc<LocalProblem> {
        let p = &self.problem;
        match &p.data {
            DataSource::Files(locals) => locals[agent].clone(),
            DataSource::Synthetic { samples } => Arc::new(synthetic(
                p.loss,
                p.lambda,
                p.alpha,
                p.dim,
                *samples,
                self.config.seed,
                agent,
            )),
        }
    }

    /// The global objective.
    pub fn global_problem(&self) -> Problem {
        Problem {
            locals: (0..self.agents()).map(|i| self.local_problem(i)).collect(),
        }
    }

    /// Initial point of `agent`.
    pub fn initial_point(&self, agent: usize) -> Vec<f64> {
        match &self.problem.x0 {
            InitialPoints::File(rows) => rows[agent].clone(),
            InitialPoints::UnitCube => {
                let mut r = rng::stream(self.config.seed, agent as u64, Purpose::InitialPoint);
                (0..self.problem.dim)
                    .map(|_| rng::uniform01(&mut r))
                    .collect()
            }
        }
    }
}

/// Synthetic data of one agent, as in the paper: features `N(0, I_d)`;
/// logistic labels uniform on `{−1, +1}`; least-squares targets
/// `a·z_i + 0.1 ε` with an agent-specific `z_i ~ N(0, I_d)`, so agents'
/// minimizers differ.
pub fn synthetic(
    loss: Loss,
    lambda: f64,
    alpha: f64,
    dim: usize,
    samples: usize,
    seed: u64,
    agent: usize,
) -> LocalProblem {
    use rand::Rng as _;
    let mut r = rng::stream(seed, agent as u64, Purpose::Data);
    if loss == Loss::Quadratic {
        // the agent's centre c_i ~ N(0, I_d)
        let centre = (0..dim).map(|_| StandardNormal.sample(&mut r)).collect();
        return LocalProblem::new(loss, lambda, alpha, dim, Vec::new(), centre);
    }
    let z: Vec<f64> = match loss {
        Loss::Squared => (0..dim).map(|_| StandardNormal.sample(&mut r)).collect(),
        Loss::Logistic | Loss::Quadratic => Vec::new(),
    };
    let mut features = Vec::with_capacity(samples * dim);
    let mut targets = Vec::with_capacity(samples);
    for _ in 0..samples {
        let start = features.len();
        features.extend((0..dim).map(|_| -> f64 { StandardNormal.sample(&mut r) }));
        let t = match loss {
            Loss::Logistic => {
                if r.next_u64() & 1 == 1 {
                    1.0
                } else {
                    -1.0
                }
            }
            Loss::Squared | Loss::Quadratic => {
                let a = &features[start..];
                let noise: f64 = StandardNormal.sample(&mut r);
                a.iter().zip(&z).map(|(x, y)| x * y).sum::<f64>() + 0.1 * noise
            }
        };
        targets.push(t);
    }
    LocalProblem::new(loss, lambda, alpha, dim, features, targets)
}

#[cfg(test)]
mod tests;
