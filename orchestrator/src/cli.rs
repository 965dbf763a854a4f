//! Command-line arguments: every subcommand's, here, so that `command/`
//! depends on this module and never the other way.

pub use crate::summary::Engine;
use clap::{Parser, Subcommand, ValueEnum};
pub use node::protocol::TransportKind;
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
    /// Validate a config, or a sweep file and every grid point, and print
    /// what it would run.
    Check {
        /// The config or sweep file.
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
    /// Compare transports end to end: iceoryx2, Unix sockets and zenoh.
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
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    pub transport: TransportKind,
    /// Run the agents on the hosts of this file (see the README's Several
    /// hosts).
    #[arg(long, conflicts_with = "external")]
    pub hosts: Option<PathBuf>,
    /// Start no agent: wait for the run's agents, started by someone else
    /// (`srun`, `mpirun`: `cpsgd-node --join`), to join at `--listen`.
    #[arg(long, requires = "listen")]
    pub external: bool,
    /// With `--external`: the zenoh endpoint the agents join at
    /// (`tcp/0.0.0.0:7447`).
    #[arg(long, value_name = "tcp/ADDRESS:PORT", requires = "external")]
    pub listen: Option<String>,
    /// Across hosts, plain TCP instead of mutually authenticated TLS: for
    /// a network where everyone who can reach the endpoints is trusted.
    #[arg(long)]
    pub insecure: bool,
    /// Override `rounds` (0 is left to the config's validation).
    #[arg(long, value_parser = whole_number, allow_hyphen_values = true)]
    pub rounds: Option<u64>,
    /// Override `seed`.
    #[arg(long, value_parser = whole_number, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Run every experiment for seeds seed, seed + 1, …, seed + N − 1
    /// (overrides `[report] seeds`).
    #[arg(long, value_name = "N", value_parser = seed_count, allow_hyphen_values = true)]
    pub seeds: Option<u64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `cpsgd sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file: a base config and a [grid] of keys over values.
    pub sweep: PathBuf,
    /// Output folder (default: runs/sweep-<sweep file stem>, or
    /// runs/<stem> when the stem starts with "sweep"); running the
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
    #[arg(long, default_value_t = 3.0, value_parser = factor)]
    pub threshold: f64,
    /// Allowed regression of an absolute median round time: fail when it
    /// grows above baseline × this.
    #[arg(long, default_value_t = 3.0, value_parser = factor)]
    pub abs_threshold: f64,
    /// A tenth of the rounds: a quick look, noisier.
    #[arg(long)]
    pub quick: bool,
    /// Runs per case; the one with the lowest median counts (where
    /// processes land on cores is luck on a small machine).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeat: u32,
    /// Place the agents on the hosts of this file and measure zenoh and
    /// auto across them (repeatable: each topology takes the first file
    /// that fits its number of agents; a topology no file fits is skipped).
    #[arg(long)]
    pub hosts: Vec<PathBuf>,
    /// With `--hosts`: zenoh across hosts over plain TCP instead of
    /// mutually authenticated TLS (to measure what TLS costs).
    #[arg(long, requires = "hosts")]
    pub insecure: bool,
    /// Also run every case on this host with OpenMPI (the same exchange in
    /// C, built with `mpicc`; needs `mpicc` and `mpirun` on PATH).
    #[arg(long)]
    pub mpi: bool,
    /// Measure only this topology (repeatable; default: both).
    #[arg(long = "topology", value_enum, value_name = "TOPOLOGY")]
    pub topologies: Vec<BenchTopology>,
    /// Measure only this payload, in bytes: 64, 4096 or 1048576
    /// (repeatable; default: all three).
    #[arg(long = "payload", value_name = "BYTES", value_parser = bench_payload)]
    pub payloads: Vec<usize>,
    /// Measure only this transport (repeatable; default: every one this
    /// build carries). `--compare` then checks only the baseline's cases
    /// of the selection.
    #[arg(long = "transport", value_enum, value_name = "TRANSPORT")]
    pub transports: Vec<TransportKind>,
    /// The agent binary (default: `cpsgd-node` next to `cpsgd`).
    #[arg(long)]
    pub node_bin: Option<PathBuf>,
}

/// The graphs `cpsgd bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchTopology {
    /// Two agents, one edge.
    Pingpong,
    /// The paper's graph, six agents.
    Paper,
}

impl BenchTopology {
    /// Every topology, in the order measured.
    pub const ALL: [BenchTopology; 2] = [BenchTopology::Pingpong, BenchTopology::Paper];

    /// Its name in the report and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BenchTopology::Pingpong => "pingpong",
            BenchTopology::Paper => "paper",
        }
    }

    /// Its agents (MPI: ranks).
    pub fn agents(self) -> usize {
        match self {
            BenchTopology::Pingpong => 2,
            BenchTopology::Paper => 6,
        }
    }
}

/// The payloads `cpsgd bench` measures, in bytes.
pub const BENCH_PAYLOADS: [usize; 3] = [64, 4096, 1 << 20];

/// `--payload`: one of [`BENCH_PAYLOADS`].
pub fn bench_payload(s: &str) -> Result<usize, String> {
    let n = s.trim().parse::<usize>().ok();
    match n.filter(|n| BENCH_PAYLOADS.contains(n)) {
        Some(n) => Ok(n),
        None => Err(format!(
            "expected one of the payloads {}",
            BENCH_PAYLOADS.map(|p| p.to_string()).join(", ")
        )),
    }
}

/// A whole number, 0 or more (a `-5` is read as a value and refused here,
/// rather than taken for an unknown flag, whose tip would not help).
pub fn whole_number(s: &str) -> Result<u64, String> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| "expected a whole number (0, 1, 2, …)".to_string())
}

/// A number of seeds: 1 to [`shared::config::MAX_SEEDS`].
pub fn seed_count(s: &str) -> Result<u64, String> {
    let max = shared::config::MAX_SEEDS;
    match s.trim().parse::<u64>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!("expected a whole number of seeds from 1 to {max}")),
    }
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
        assert_eq!(seed_count("3"), Ok(3));
        assert!(seed_count("0").is_err());
        assert!(seed_count("1001").is_err());
        assert!(seed_count("two").is_err());
        assert_eq!(factor("3"), Ok(3.0));
        assert!(factor("0").is_err());
        assert!(factor("0.5").is_err());
        assert!(factor("NaN").is_err());
    }

    #[test]
    fn only_the_measured_payloads_are_accepted() {
        assert_eq!(bench_payload("4096"), Ok(4096));
        assert_eq!(bench_payload(" 1048576 "), Ok(1 << 20));
        for bad in ["65", "0", "-64", "1 KiB", ""] {
            let e = bench_payload(bad).unwrap_err();
            assert!(e.contains("64, 4096, 1048576"), "{bad}: {e}");
        }
    }

    #[test]
    fn bench_filters_repeat_and_refuse_what_is_not_measured() {
        let parse = |args: &[&str]| Cli::try_parse_from([&["cpsgd", "bench"], args].concat());
        let cli = parse(&[
            "--topology",
            "paper",
            "--payload",
            "64",
            "--payload",
            "4096",
        ])
        .unwrap();
        let Command::Bench(b) = cli.command else {
            panic!("not bench")
        };
        assert_eq!(b.topologies, [BenchTopology::Paper]);
        assert_eq!(b.payloads, [64, 4096]);
        assert!(b.transports.is_empty());
        assert!(parse(&["--topology", "ring"]).is_err());
        assert!(parse(&["--payload", "100"]).is_err());
        assert!(parse(&["--transport", "tcp"]).is_err());
    }
}
