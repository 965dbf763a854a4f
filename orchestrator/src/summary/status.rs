//! How an experiment ended, and which engine ran it.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
