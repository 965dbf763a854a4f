//! The process engine: one `cpsgd-node` process per agent, supervised by
//! [`crate::process`]. This is its side of [`Engine`]: the options it is
//! run with and how its outcome reads as a seed's.

use super::{Cut, Engine, SeedOutcome, SeedTask};
use crate::failure::{CmdResult, Failure};
use crate::process;
use crate::summary;
use node::protocol::TransportKind;
use shared::config::Plan;
use std::path::{Path, PathBuf};

/// One OS process per agent.
#[derive(Debug, Clone)]
pub struct Processes {
    /// The agent binary.
    pub node_bin: PathBuf,
    /// How agents exchange messages.
    pub transport: TransportKind,
    /// The hosts agents run on (none: all on this host).
    pub hosts: Option<shared::hosts::Hosts>,
    /// Start no agent: wait for agents to join at this zenoh endpoint.
    pub external: Option<String>,
    /// Across hosts, plain TCP instead of TLS.
    pub insecure: bool,
    /// Remove the leftovers of dead cpsgd runs before the first seed.
    pub clean_dead_runs: bool,
}

impl Processes {
    /// The engine with agents from `node_bin` (default: found beside this
    /// program), all on this host over iceoryx2; a missing binary is bad
    /// usage.
    pub fn new(node_bin: Option<&Path>) -> CmdResult<Processes> {
        Ok(Processes {
            node_bin: process::spawn::node_binary(node_bin).map_err(Failure::Usage)?,
            transport: TransportKind::Iceoryx2,
            hosts: None,
            external: None,
            insecure: false,
            clean_dead_runs: false,
        })
    }

    /// Removes what dead cpsgd runs left behind, and says what, unless
    /// `quiet`.
    pub fn clean_dead_runs(quiet: bool) {
        let removed = crate::command::clean::remove_dead_runs();
        if !quiet {
            crate::command::clean::report(&removed);
        }
    }

    fn options(&self, seed: &SeedTask<'_>) -> process::spawn::Options {
        process::spawn::Options {
            transport: self.transport,
            bench_payload: None,
            announce: !seed.quiet && seed.first,
            hosts: self.hosts.clone(),
            seed: seed.layout.seed,
            external: self.external.clone(),
            insecure: self.insecure,
            stop: seed.stop,
        }
    }
}

impl Engine for Processes {
    fn kind(&self) -> summary::Engine {
        summary::Engine::Processes
    }

    fn transport(&self) -> Option<TransportKind> {
        Some(self.transport)
    }

    /// A changing graph's links are modelled point to point only: a
    /// shared uplink or a broadcast medium depends on messages a receiver
    /// never sees.
    fn refuse(&self, plan: &Plan) -> CmdResult {
        let shared_medium = plan
            .network
            .as_ref()
            .is_some_and(|n| n.medium != shared::links::Medium::PointToPoint);
        if shared_medium && plan.changing_graph().is_some() {
            return Err(Failure::Usage(anyhow::anyhow!(
                "network.medium: the process engine runs a changing graph on point-to-point links only; `--engine in-process` runs this one"
            )));
        }
        Ok(())
    }

    fn run_seed(&self, seed: &SeedTask<'_>) -> CmdResult<SeedOutcome> {
        if self.clean_dead_runs && seed.first {
            Processes::clean_dead_runs(seed.quiet);
        }
        let o = process::run(
            seed.inst,
            seed.layout,
            &self.node_bin,
            &self.options(seed),
            seed.bars,
        )
        .map_err(Failure::of_run)?;
        if !o.leftovers.is_empty() && !seed.quiet {
            eprintln!(
                "note: removed {} shared-memory files the agents left behind",
                o.leftovers.len()
            );
        }
        Ok(SeedOutcome {
            experiments: o.experiments,
            cut: cut_of(o.partial, o.failure),
            clocks: o.clocks,
        })
    }
}

/// The cut of the process engine's two holders: a failure, with what
/// stopped; else a stop.
fn cut_of(partial: Option<String>, failure: Option<anyhow::Error>) -> Option<Cut> {
    match (partial, failure) {
        (partial, Some(error)) => Some(Cut::Failed {
            // the supervisor names what stopped whenever an agent failed
            reason: partial.unwrap_or_else(|| "an agent failed".into()),
            error,
        }),
        (Some(why), None) => Some(Cut::Interrupted(why)),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reason(cut: Option<Cut>) -> Option<(bool, String)> {
        cut.map(|c| match c {
            Cut::Failed { reason, .. } => (true, reason),
            Cut::Interrupted(why) => (false, why),
        })
    }

    #[test]
    fn a_failure_decides_over_a_stop_and_keeps_what_stopped() {
        let both = cut_of(
            Some("interrupted by SIGINT".into()),
            Some(anyhow::anyhow!("bad telemetry")),
        );
        assert_eq!(reason(both), Some((true, "interrupted by SIGINT".into())));
        let failed = cut_of(None, Some(anyhow::anyhow!("agent 1 exited")));
        assert_eq!(reason(failed), Some((true, "an agent failed".into())));
        let stopped = cut_of(Some("interrupted by SIGTERM".into()), None);
        assert_eq!(
            reason(stopped),
            Some((false, "interrupted by SIGTERM".into()))
        );
        assert!(cut_of(None, None).is_none());
    }
}
