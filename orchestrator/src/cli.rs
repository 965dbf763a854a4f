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
    /// Compare transports end to end: iceoryx2, Unix sockets and zenoh.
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
    /// zenoh over TCP for every edge (on one host: loopback).
    Zenoh,
    /// iceoryx2 between agents on the same host, zenoh across hosts.
    Auto,
}

impl TransportArg {
    /// The name agents and summaries use.
    pub fn name(self) -> &'static str {
        match self {
            TransportArg::Iceoryx2 => "iceoryx2",
            TransportArg::Uds => "uds",
            TransportArg::Zenoh => "zenoh",
            TransportArg::Auto => "auto",
        }
    }
}

/// `cpsgd run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Config file; without one, the embedded paper config.
    pub config: Option<PathBuf>,
    /// Output folder (default: a new runs/<config name>-<UTC time>). It
    /// must not exist or be empty.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace `--out` when it holds an earlier cpsgd run (and nothing else).
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Engine.
    #[arg(long, value_enum, default_value_t = Engine::Processes)]
    pub engine: Engine,
    /// The agent binary (default: `cpsgd-node` next to `cpsgd`).
    #[arg(long)]
    pub node_bin: Option<PathBuf>,
    /// How agents exchange messages (process engine).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// Run the agents on the hosts of this file (see the README's Hosts).
    #[arg(long)]
    pub hosts: Option<PathBuf>,
    /// Override `rounds` (0 is left to the config's validation).
    #[arg(long, value_parser = whole_number, allow_hyphen_values = true)]
    pub rounds: Option<u64>,
    /// Override `seed`.
    #[arg(long, value_parser = whole_number, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// A whole number, 0 or more (a `-5` is read as a value and refused here,
/// rather than taken for an unknown flag, whose tip would not help).
pub fn whole_number(s: &str) -> Result<u64, String> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| "expected a whole number (0, 1, 2, …)".to_string())
}

/// A factor of 1 or more (a regression threshold).
pub fn factor(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 1.0 => Ok(v),
        _ => Err("expected a number of at least 1 (a factor)".to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_checked() {
        assert_eq!(whole_number("0"), Ok(0));
        assert!(whole_number("-1").is_err());
        assert_eq!(factor("3"), Ok(3.0));
        assert!(factor("0").is_err());
        assert!(factor("0.5").is_err());
        assert!(factor("NaN").is_err());
    }
}
