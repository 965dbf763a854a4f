//! Exit-code policy: 0 ok, 1 the run failed, 2 bad usage or configuration.

use std::fmt::Display;

/// Why a command failed, and so which exit code it gets.
#[derive(Debug)]
pub enum Failure {
    /// Bad usage, config or input file: exit 2, nothing was run.
    Usage(anyhow::Error),
    /// The run itself failed (a node died, a timeout, divergence): exit 1.
    Run(anyhow::Error),
}

impl Failure {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Run(_) => 1,
        }
    }

    /// How a failed run exits: agents of another build than this one are
    /// a bad installation (exit 2), anything else a failed run (exit 1).
    pub fn of_run(e: anyhow::Error) -> Failure {
        if e.chain().any(|c| c.is::<node::version::VersionMismatch>()) {
            Failure::Usage(e)
        } else {
            Failure::Run(e)
        }
    }

    /// The underlying error.
    pub fn error(&self) -> &anyhow::Error {
        match self {
            Failure::Usage(e) | Failure::Run(e) => e,
        }
    }
}

/// Result of a command.
pub type CmdResult<T = ()> = Result<T, Failure>;

/// Classifies an error as usage or run failure, with context.
pub trait Classify<T> {
    /// A usage error, with context.
    fn usage_ctx(self, ctx: impl Display + Send + Sync + 'static) -> CmdResult<T>;
    /// A run failure (exit 1), with context.
    fn run_ctx(self, ctx: impl Display + Send + Sync + 'static) -> CmdResult<T>;
}

impl<T, E: Into<anyhow::Error>> Classify<T> for Result<T, E> {
    fn usage_ctx(self, ctx: impl Display + Send + Sync + 'static) -> CmdResult<T> {
        self.map_err(|e| Failure::Usage(e.into().context(ctx)))
    }
    fn run_ctx(self, ctx: impl Display + Send + Sync + 'static) -> CmdResult<T> {
        self.map_err(|e| Failure::Run(e.into().context(ctx)))
    }
}
