//! The resolved config, [`Plan`], and what it answers: each agent's
//! objective and initial point, the seeds, an agent's share of it.

use super::optimum::OptimumSpec;
use super::schema::Config;
use crate::algorithm::ExperimentSpec;
use crate::graph::Graph;
use crate::problem::{
    Layers, LocalProblem, Loss, OracleKind, Problem, synthetic, write_csv_row, write_libsvm,
};
use crate::rng::{self, Purpose};
use std::sync::Arc;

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
    /// One agent's own file, given with its plan: the plan of an agent
    /// process holds no other agent's data.
    Own {
        /// The agent.
        agent: usize,
        /// Its objective.
        local: Arc<LocalProblem>,
    },
}

/// Where the initial points come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialPoints {
    /// Uniform on `[0,1]^d`, from each agent's stream.
    UnitCube,
    /// One point for every agent: an mlp's keyed Glorot-uniform weights
    /// with zero biases, softmax regression's zero.
    Shared(Vec<f64>),
    /// Parsed from a CSV file.
    File(Vec<Vec<f64>>),
    /// One agent's row of that file, given with its plan.
    Own {
        /// The agent.
        agent: usize,
        /// Its initial point.
        x0: Vec<f64>,
    },
}

/// What an agent process is given in place of the input files a config
/// names: its own share only, so no agent reads (or needs) another
/// agent's files, and start-up is O(n) over the run.
#[derive(Debug, Clone, Copy, Default)]
pub struct AgentInputs<'a> {
    /// Its samples as LIBSVM text (with `problem.data_files`).
    pub data: Option<&'a str>,
    /// Its initial point as one CSV row (with `problem.x0_file`).
    pub x0: Option<&'a str>,
}

/// An agent's share of a plan, as [`Plan::agent_share`] builds it.
#[derive(Debug, Clone)]
pub struct AgentShare {
    /// The config the agent runs.
    pub config: Config,
    /// Its samples as LIBSVM text, when the config reads data files.
    pub data: Option<String>,
    /// Its initial point as a CSV row, when the config reads an x0 file.
    pub x0: Option<String>,
}

impl AgentShare {
    /// The inputs for [`Plan::resolve_agent`].
    pub fn inputs(&self) -> AgentInputs<'_> {
        AgentInputs {
            data: self.data.as_deref(),
            x0: self.x0.as_deref(),
        }
    }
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
    /// How `x*` is found, or the `x*` given.
    pub optimum: OptimumSpec,
    /// A classifier's layers (`d` is their parameters).
    pub layers: Option<Layers>,
    /// A classifier's held-out samples (not in an agent's plan).
    pub test: Option<Arc<LocalProblem>>,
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
    /// The modelled network, if `[network]` is given.
    pub network: Option<crate::links::Network>,
    /// Stragglers, outages and the time-varying graph, if any is given.
    pub dynamics: Option<crate::dynamics::Dynamics>,
}

/// Most repeats a run takes (`report.seeds`): each is a whole run.
pub const MAX_SEEDS: u64 = 1000;

impl Plan {
    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.graph.len()
    }

    /// The goal of the "to target" figures: `[report] target`, else `R_k`
    /// below `residual_target` (the resolved `target_residual`).
    pub fn goal(&self, residual_target: f64) -> crate::metrics::Goal {
        match self.config.report.target {
            Some(g) => crate::metrics::Goal::TestAccuracy(g.test_accuracy),
            None => crate::metrics::Goal::Residual(residual_target),
        }
    }

    /// The dynamics when the graph changes from round to round (a
    /// time-varying topology or an outage), else `None`.
    pub fn changing_graph(&self) -> Option<&crate::dynamics::Dynamics> {
        self.dynamics.as_ref().filter(|d| d.changes_graph())
    }

    /// Rounds per experiment.
    pub fn rounds(&self) -> u64 {
        self.config.rounds
    }

    /// The seeds every experiment runs for: `seed`, `seed + 1`, …,
    /// `report.seeds` of them (validated not to overflow).
    pub fn seeds(&self) -> std::ops::Range<u64> {
        let s = self.config.seed;
        s..s + self.config.report.seeds.unwrap_or(1)
    }

    /// The objective of `agent`: parsed, or generated from its data stream.
    pub fn local_problem(&self, agent: usize) -> Arc<LocalProblem> {
        let p = &self.problem;
        match &p.data {
            DataSource::Files(locals) => locals[agent].clone(),
            DataSource::Own { agent: own, local } => {
                assert_eq!(*own, agent, "an agent's plan holds only its own data");
                local.clone()
            }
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

    /// Samples of every agent together (in an agent's plan: its own).
    pub fn total_samples(&self) -> usize {
        match &self.problem.data {
            DataSource::Synthetic { samples } => samples * self.agents(),
            DataSource::Files(locals) => locals.iter().map(|l| l.samples()).sum(),
            // an agent's plan knows its own samples only
            DataSource::Own { local, .. } => local.samples(),
        }
    }

    /// Said before the optimum search, when the search is sure to be slow
    /// and its `x*` far off: `d` at least the number of samples makes the
    /// data linearly separable (points in general position), so the
    /// logistic loss keeps falling along a separating direction and the
    /// bounded regularizer cannot hold a minimum near the data.
    pub fn optimum_warning(&self) -> Option<String> {
        let (d, m) = (self.problem.dim, self.total_samples());
        let searched = self.problem.optimum.given.is_none();
        (searched && self.problem.loss == Loss::Logistic && d >= m).then(|| {
            format!(
                "problem.dim = {d} is at least the {m} samples: the data are separable, so the logistic \
                 loss has no minimum near them and the x* search may take very long and end far \
                 away; least squares, a quadratic, more samples or problem.x_star_file avoid it"
            )
        })
    }

    /// What agent `agent`'s process is given: the config it runs (the
    /// dimension made explicit, since no other agent's file is there to
    /// infer it from) and its own data and initial point, for
    /// [`Plan::resolve_agent`].
    pub fn agent_share(&self, agent: usize) -> AgentShare {
        let mut config = self.config.clone();
        config.problem.dim = Some(self.problem.dim as u64);
        if let Some(layers) = &self.problem.layers {
            // an agent's own samples may miss a class, and carry no
            // dimension of their own
            config.problem.dim = Some(layers.features() as u64);
            config.problem.classes = Some(layers.classes() as u64);
        }
        let data = matches!(
            self.problem.data,
            DataSource::Files(_) | DataSource::Own { .. }
        )
        .then(|| {
            let local = self.local_problem(agent);
            write_libsvm(&local.feature_rows(), &local.targets, local.feature_dim())
        });
        let x0 = matches!(
            self.problem.x0,
            InitialPoints::File(_) | InitialPoints::Own { .. }
        )
        .then(|| write_csv_row(&self.initial_point(agent)));
        AgentShare { config, data, x0 }
    }

    /// The global objective.
    pub fn global_problem(&self) -> Problem {
        Problem {
            locals: (0..self.agents()).map(|i| self.local_problem(i)).collect(),
            test: self.problem.test.clone(),
        }
    }

    /// Initial point of `agent`.
    pub fn initial_point(&self, agent: usize) -> Vec<f64> {
        match &self.problem.x0 {
            InitialPoints::File(rows) => rows[agent].clone(),
            InitialPoints::Own { agent: own, x0 } => {
                assert_eq!(*own, agent, "an agent's plan holds only its own x0");
                x0.clone()
            }
            InitialPoints::Shared(x) => x.clone(),
            InitialPoints::UnitCube => {
                let mut r = rng::stream(self.config.seed, agent as u64, Purpose::InitialPoint);
                (0..self.problem.dim)
                    .map(|_| rng::uniform01(&mut r))
                    .collect()
            }
        }
    }
}
