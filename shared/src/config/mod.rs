//! The TOML config: its schema, validation, and the resolved [`Plan`].
//!
//! Parsing uses serde with `deny_unknown_fields`, so a misspelt key is an
//! error naming it. [`Plan::resolve`] then checks every value and every
//! input file before anything runs; each error names the key or file.
//!
//! `schema` is the file format, `syntax` turns a TOML or type error into
//! one line naming its key, `plan` is the resolved [`Plan`] and what it
//! answers, `resolve` validates a config into it, section by section
//! (the sections' own keys in `algorithms`, `claims`, `dynamics`,
//! `learning`, `network`, `optimum`); `error` and `checks` are what they
//! all share. The modules point one way: nothing a module uses uses it.

mod algorithms;
mod checks;
mod claims;
mod dynamics;
mod error;
mod learning;
mod network;
mod optimum;
mod plan;
mod resolve;
mod schema;
mod syntax;

pub use claims::{ClaimConfig, ClaimKind, retain_claims};
pub use error::ConfigError;
pub use learning::{GoalConfig, SplitConfig, SplitName};
pub use optimum::{DEFAULT_TOLERANCE, GivenOptimum, OptimumConfig, OptimumSpec};
pub use plan::{AgentInputs, AgentShare, DataSource, InitialPoints, MAX_SEEDS, Plan, ProblemSpec};
pub use schema::{
    ComputeName, Config, DelayConfig, DynamicsConfig, ExperimentConfig, GraphConfig, GraphKind,
    LinkConfig, LinkDownConfig, NetworkConfig, OracleName, PAPER_CONFIG, Param, ProblemConfig,
    ProblemKind, ReportConfig, RuntimeConfig, StragglerConfig, Target, TimeVaryingConfig,
    TimeVaryingName, WaitKind,
};

#[cfg(test)]
mod tests;
