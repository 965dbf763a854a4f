//! Command-line arguments: every subcommand's, here, so that `command/`
//! depends on this module and never the other way.

pub use crate::summary::Engine;
use clap::{Parser, Subcommand, ValueEnum};
pub use node::transport::TransportKind;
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
    Sweep(SweepArgs),
    /// Redraw the plots and the HTML page of a run folder from its files.
    Report {
        /// The run folder (holding summary.json).
        dir: PathBuf,
    },
    /// Compare transports end to end: iceoryx2 against Unix sockets.
    Bench(BenchArgs),
    /// Remove shared memory left by cpsgd runs that died.
    Clean,
}

/// The engines, as `--engine` values.
impl ValueEnum for Engine {
    fn value_variants<'a>() -> &'a [Self] {
        &[Engine::Processes, Engine::InProcess]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.name()).help(match self {
                Engine::Processes => {
                    "One `cpsgd-node` process per agent, over iceoryx2 shared memory"
                }
                Engine::InProcess => "Every agent in one process, one thread per experiment",
            }),
        )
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
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    pub transport: TransportKind,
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

/// `cpsgd sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file: a base config and a [grid] of keys over values.
    pub sweep: PathBuf,
    /// Output folder (default: runs/sweep-<sweep file stem>); running the
    /// same sweep into the same folder again resumes it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Grid points run at once.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub jobs: u16,
    /// Engine of every run.
    #[arg(long, value_enum, default_value_t = Engine::Processes)]
    pub engine: Engine,
    /// The agent binary (default: `cpsgd-node` next to `cpsgd`).
    #[arg(long)]
    pub node_bin: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Arguments of `cpsgd bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Where to write the results (default: runs/bench-<UTC time>/bench.json).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A baseline to compare against; exit 1 when a figure regressed.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Allowed regression of an in-run ratio (UDS median over iceoryx2
    /// median): fail when it shrinks below baseline / threshold.
    #[arg(long, default_value_t = 3.0)]
    pub threshold: f64,
    /// Allowed regression of an absolute median round time: fail when it
    /// grows above baseline × this.
    #[arg(long, default_value_t = 3.0)]
    pub abs_threshold: f64,
    /// A tenth of the rounds: a quick look, noisier.
    #[arg(long)]
    pub quick: bool,
    /// Runs per case; the one with the lowest median counts (where
    /// processes land on cores is luck on a small machine).
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// The agent binary (default: `cpsgd-node` next to `cpsgd`).
    #[arg(long)]
    pub node_bin: Option<PathBuf>,
}
