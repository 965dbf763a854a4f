//! `cpsgd`: runs decentralized stochastic optimization with compressed
//! communication, one OS process per agent, and reports what it measured.

mod claims;
mod cli;
mod command;
mod failure;
mod output;
mod process;
mod report;
mod summary;

use clap::Parser as _;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match command::dispatch(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error());
            ExitCode::from(f.code())
        }
    }
}
