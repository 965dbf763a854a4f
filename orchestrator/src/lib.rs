//! `cpsgd`: runs decentralized stochastic optimization with compressed
//! communication, one OS process per agent, and reports what it measured.
//!
//! The whole program is [`main`], which the `cpsgd` binary calls. It is a
//! library so that the integration tests can turn on its features (see
//! `Cargo.toml`): nothing else is public.

#[macro_use]
mod say;

mod claims;
mod cli;
mod command;
mod engine;
mod failure;
mod features;
mod outdir;
mod output;
mod process;
mod progress;
#[cfg(test)]
mod reference;
mod report;
mod seeds;
mod stop;
mod summary;

use clap::Parser as _;
use std::process::ExitCode;

/// The `cpsgd` program.
pub fn main() -> ExitCode {
    // started under the agent's name (see process::spawn): be the agent
    if let Some(args) = process::spawn::invoked_as_agent() {
        return node::run_agent(args);
    }
    node::setup_process();
    let args = cli::Cli::parse();
    // logging through `tracing`, filtered by RUST_LOG (default: warnings,
    // but zenoh's only from errors: it warns about features cpsgd turns off
    // on purpose, such as gossip)
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(
            "warn,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error,zenoh_link_tls=error,zenoh_config=error",
        )
    });
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // colour codes only for a person at a terminal, never into a file
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
    match command::dispatch(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error());
            ExitCode::from(f.code())
        }
    }
}
