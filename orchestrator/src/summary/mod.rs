//! `summary.json`: what a run did and measured, documented in docs/reference/summary.md
//! (its JSON Schema is generated from these types).
//! This module owns the format: its types (with the claims' and the
//! latency percentiles'), building an experiment's entry, and reading a
//! file back. Everything that writes or reads a summary goes through it.
//!
//! By section: `run` the whole file, `experiment` one experiment's entry,
//! `seeds` a run over seeds, `claims` the paper's claims, `optimum` the
//! evidence for `x*`, `status` how an experiment ended; `file` writes and
//! reads it, `fields` says how some fields are written. The modules point
//! one way: `run` uses the sections, which use `status` and `fields`.

mod claims;
mod experiment;
mod fields;
mod file;
mod optimum;
mod run;
mod seeds;
mod status;

pub use claims::{Claim, SeedVerdict, Verdict};
pub use experiment::{ExperimentSummary, Latency, Percentiles, experiment_summary};
pub use file::{SUMMARY_FILE, parse, read, write};
pub use optimum::{OptimumSummary, Remark};
pub use run::{AgentClock, DynamicsSummary, GraphSummary, RunStatus, Summary};
pub use seeds::{SeedFigures, SeedRun, SeedStats, Spread};
pub use status::{Engine, Status};

#[cfg(test)]
mod tests;
