//! Command-line arguments.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Decentralized stochastic optimization with compressed communication,
/// one OS process per agent over shared memory.
#[derive(Debug, Parser)]
#[command(name = "cpsgd", version, about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the experiments of a config (default: the paper's experiment).
    Run(RunArgs),
    /// Validate a config and print what it would run.
    Check {
        /// The config file.
        config: PathBuf,
    },
    /// Run a config over a grid of overrides, resumably, and draw the
    /// bits-to-accuracy frontier.
    Sweep(crate::command::sweep::SweepArgs),
    /// Redraw the plots and the HTML page of a run folder from its files.
    Report {
        /// The run folder (holding summary.json).
        dir: PathBuf,
    },
    /// Compare transports end to end: iceoryx2 against Unix sockets.
    Bench(crate::command::bench::BenchArgs),
    /// Remove shared memory left by cpsgd runs that died.
    Clean,
}

/// Which engine runs the agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Engine {
    /// One `cpsgd-node` process per agent, over iceoryx2 shared memory.
    Processes,
    /// Every agent in one process, one thread per experiment.
    InProcess,
}

/// Data-plane transport of the process engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    /// Zero-copy iceoryx2 shared memory.
    Iceoryx2,
    /// Unix-domain stream sockets, the baseline.
    Uds,
}

impl TransportArg {
    /// The name agents and summaries use.
    pub fn name(self) -> &'static str {
        match self {
            TransportArg::Iceoryx2 => "iceoryx2",
            TransportArg::Uds => "uds",
        }
    }
}

/// `cpsgd run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Config file; without one, the embedded paper config.
    pub config: Option<PathBuf>,
    /// Output folder (default: runs/<config name>-<UTC time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Engine.
    #[arg(long, value_enum, default_value_t = Engine::Processes)]
    pub engine: Engine,
    /// The agent binary (default: `cpsgd-node` next to `cpsgd`).
    #[arg(long)]
    pub node_bin: Option<PathBuf>,
    /// How agents exchange messages (process engine).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// Override `rounds`.
    #[arg(long)]
    pub rounds: Option<u64>,
    /// Override `seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}
