//! One module per subcommand; this one dispatches and holds what they share.

pub mod bench;
mod check;
pub mod clean;
mod report;
pub mod run;
pub mod sweep;

use crate::cli::{Cli, Command};
use crate::failure::{Classify, CmdResult};
use shared::config::{Config, Plan};
use std::path::{Path, PathBuf};

/// Runs the parsed command line.
pub fn dispatch(cli: Cli) -> CmdResult {
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Check { config } => check::check(&config),
        Command::Report { dir } => report::report(&dir),
        Command::Bench(args) => bench::bench(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Clean => clean::clean(),
    }
}

/// A config as loaded, before overrides.
pub struct Loaded {
    /// The config, paths made absolute.
    pub config: Config,
    /// Short name for output folders: the file stem or `paper`.
    pub name: String,
    /// Where it came from, for messages.
    pub source: String,
    /// The config's text as written, comments included.
    pub text: String,
}

/// Reads and parses a config file, or the embedded paper config.
pub fn load_config(path: Option<&Path>) -> CmdResult<Loaded> {
    let Some(path) = path else {
        let cwd = std::env::current_dir().usage_ctx("cannot read the current folder")?;
        let mut config = Config::paper();
        config.absolutize_paths(&cwd);
        return Ok(Loaded {
            config,
            name: "paper".into(),
            source: "the embedded paper config".into(),
            text: shared::config::PAPER_CONFIG.to_string(),
        });
    };
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).usage_ctx(format!("cannot read config {source}"))?;
    let mut config = Config::parse(&text).usage_ctx(format!("config {source}"))?;
    let base = path
        .parent()
        .map(Path::to_path_buf)
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    let base = std::path::absolute(&base).usage_ctx("cannot resolve the config's folder")?;
    config.absolutize_paths(&base);
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    Ok(Loaded {
        config,
        name,
        source,
        text,
    })
}

/// Validates a loaded config into a plan.
pub fn resolve(loaded: &Loaded) -> CmdResult<Plan> {
    Plan::resolve(loaded.config.clone()).usage_ctx(format!("config {}", loaded.source))
}

/// Checks every further seed's plan: another seed may draw, say, a graph
/// that is not connected. A bad one is bad usage.
pub fn check_seed_plans(plan: &Plan, source: &str) -> CmdResult {
    for s in plan.seeds().skip(1) {
        crate::seeds::plan(plan, s).map_err(|e| {
            crate::failure::Failure::Usage(anyhow::anyhow!("config {source}, seed {s}: {e}"))
        })?;
    }
    Ok(())
}
