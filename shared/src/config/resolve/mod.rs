//! Validation of a config into a [`Plan`]: every value checked, every
//! input file read, section by section in a fixed order (the first error
//! found is the one reported).

mod data;
mod experiments;
mod graph;
mod problem;

use super::checks::positive;
use super::error::{ConfigError, invalid};
use super::plan::{AgentInputs, MAX_SEEDS, Plan};
use super::schema::{Config, Target};
use crate::graph::Graph;
use crate::links::Network;

/// Whose inputs a resolve reads.
#[derive(Debug, Clone, Copy)]
enum Scope<'a> {
    /// Every file the config names (the orchestrator, the in-process engine).
    All,
    /// One agent's share, given.
    Agent(usize, AgentInputs<'a>),
}

impl Plan {
    /// Validates `config` (paths already absolute) and reads every input
    /// file it names.
    pub fn resolve(config: Config) -> Result<Self, ConfigError> {
        Self::resolve_scoped(config, Scope::All)
    }

    /// The plan of agent `agent`'s process: `config` as the orchestrator
    /// resolved it (with `problem.dim` set when it reads data files), and
    /// the agent's own data and initial point in place of the files. No
    /// file is read; the plan answers [`Plan::local_problem`] and
    /// [`Plan::initial_point`] for this agent only.
    pub fn resolve_agent(
        config: Config,
        agent: usize,
        inputs: AgentInputs<'_>,
    ) -> Result<Self, ConfigError> {
        Self::resolve_scoped(config, Scope::Agent(agent, inputs))
    }

    fn resolve_scoped(config: Config, scope: Scope<'_>) -> Result<Self, ConfigError> {
        let c = &config;
        check_rounds(c)?;
        check_report(c)?;
        check_runtime(c)?;
        let graph = graph::resolve_graph(&c.graph, c.seed)?;
        let network = resolve_network(c, &graph)?;
        let dynamics = super::dynamics::resolve(c, &graph)?;
        check_agent_in_graph(scope, graph.len())?;
        let problem = problem::resolve_problem(c, graph.len(), scope)?;
        let experiments = experiments::resolve_experiments(&c.experiments, problem.dim)?;
        let names: Vec<&str> = experiments.iter().map(|e| e.name.as_str()).collect();
        super::claims::validate(&c.claims, &names)?;
        Ok(Self {
            problem,
            graph,
            experiments,
            network,
            dynamics,
            config,
        })
    }
}

/// `rounds` and `log_every`.
fn check_rounds(c: &Config) -> Result<(), ConfigError> {
    if c.rounds == 0 {
        return Err(invalid("rounds", "must be at least 1"));
    }
    if c.rounds > 1_000_000_000 {
        return Err(invalid("rounds", format!("at most 1e9, got {}", c.rounds)));
    }
    if c.log_every == 0 {
        return Err(invalid("log_every", "must be at least 1"));
    }
    Ok(())
}

/// `[report]`: the residual target and the seeds.
fn check_report(c: &Config) -> Result<(), ConfigError> {
    match c.report.target_residual {
        Target::Absolute(v) => positive("report.target_residual", v).map(drop)?,
        Target::Relative { relative } => {
            positive("report.target_residual.relative", relative)?;
        }
    }
    let Some(n) = c.report.seeds else {
        return Ok(());
    };
    if !(1..=MAX_SEEDS).contains(&n) {
        return Err(invalid(
            "report.seeds",
            format!("must be 1 to {MAX_SEEDS}, got {n}"),
        ));
    }
    if c.seed.checked_add(n - 1).is_none() {
        return Err(invalid(
            "report.seeds",
            format!("seed {} + {n} seeds passes the largest seed", c.seed),
        ));
    }
    Ok(())
}

/// `[runtime]`'s timeouts.
fn check_runtime(c: &Config) -> Result<(), ConfigError> {
    if c.runtime.round_timeout_ms == Some(0) {
        return Err(invalid("runtime.round_timeout_ms", "must be at least 1"));
    }
    if c.runtime.startup_timeout_ms == 0 {
        return Err(invalid("runtime.startup_timeout_ms", "must be at least 1"));
    }
    Ok(())
}

/// `[network]`, if given.
fn resolve_network(c: &Config, graph: &Graph) -> Result<Option<Network>, ConfigError> {
    c.network
        .as_ref()
        .map(|net| super::network::resolve(net, graph, c.seed))
        .transpose()
}

/// An agent's plan is for an agent of the graph.
fn check_agent_in_graph(scope: Scope<'_>, n: usize) -> Result<(), ConfigError> {
    match scope {
        Scope::Agent(a, _) if a >= n => Err(invalid(
            "graph",
            format!("agent {a}: the graph has only {n} agents"),
        )),
        _ => Ok(()),
    }
}
