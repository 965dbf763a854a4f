//! The two engines behind one trait: [`InProcess`] (every agent in this
//! process) and [`Processes`] (one agent process each). `cpsgd run`,
//! `cpsgd sweep` and every seed of a run go through [`Engine`].

mod in_process;
mod processes;

pub use in_process::InProcess;
pub use processes::Processes;

use crate::failure::CmdResult;
use crate::output::Layout;
use crate::progress::Bars;
use crate::stop::StopToken;
use crate::summary::{self, AgentClock, ExperimentSummary};
use node::protocol::TransportKind;
use shared::config::Plan;
use shared::engine::Instance;

/// Runs every experiment of an instance once: one seed of a run.
pub trait Engine: Sync {
    /// Its name in `summary.json` and on the command line.
    fn kind(&self) -> summary::Engine;

    /// The transport in `summary.json` (`None`: in-process).
    fn transport(&self) -> Option<TransportKind>;

    /// Refuses, as bad usage, what of `plan` this engine cannot run.
    fn refuse(&self, _plan: &Plan) -> CmdResult {
        Ok(())
    }

    /// Runs every experiment of `seed.inst` once. An error: the engine
    /// could not start it, and no experiment ran.
    fn run_seed(&self, seed: &SeedTask<'_>) -> CmdResult<SeedOutcome>;
}

/// One seed to run, and how.
pub struct SeedTask<'a> {
    /// Its plan, data and `x*`.
    pub inst: &'a Instance,
    /// Where its files go.
    pub layout: &'a Layout,
    /// One progress bar per experiment.
    pub bars: &'a Bars,
    /// The orchestrator's stop token.
    pub stop: StopToken,
    /// The run's first seed (once-per-run set-up and notes).
    pub first: bool,
    /// Print no notes.
    pub quiet: bool,
}

/// What one seed's run of every experiment gave.
pub struct SeedOutcome {
    /// One entry per experiment, in config order.
    pub experiments: Vec<ExperimentSummary>,
    /// Set when something other than an experiment ended the seed early.
    pub cut: Option<Cut>,
    /// The clocks of the agents on other hosts, measured at the start.
    pub clocks: Vec<AgentClock>,
}

/// What ended a run before its experiments did.
#[derive(Debug)]
pub enum Cut {
    /// A stop request: why (`interrupted by SIGINT`, `interrupted before
    /// seed 3`).
    Interrupted(String),
    /// Something outside the experiments failed the run (an agent, its
    /// telemetry, a further seed's `x*`): `reason` says what stopped with
    /// it, `error` what failed.
    Failed {
        reason: String,
        error: anyhow::Error,
    },
}

impl Cut {
    /// The same cut, said to be seed `seed`'s.
    pub fn of_seed(self, seed: u64) -> Cut {
        match self {
            Cut::Interrupted(why) => Cut::Interrupted(format!("seed {seed}: {why}")),
            Cut::Failed { reason, error } => Cut::Failed {
                reason: format!("seed {seed}: {reason}"),
                error: error.context(format!("seed {seed}")),
            },
        }
    }
}
