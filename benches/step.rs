//! One round of one agent, as the `step` bench times it: gradient, encode,
//! absorb the neighbours' messages, step.
//!
//! The neighbours' message is a fixed one, so the agent is not on a real
//! trajectory and drifts away over tens of thousands of rounds (at d = 10
//! it overflowed near round 19,000). Criterion runs as many rounds as it
//! likes, so the agent starts afresh every [`FRESH_EVERY`] rounds: one
//! iteration in a thousand pays one agent set-up.

use shared::algorithm::{Agent, AgentSetup, AlgorithmKind, ExperimentSpec};
use shared::compress::CompressorSpec;
use shared::config::{Config, Plan};
use std::hint::black_box;

/// Rounds after which the benchmarked agent is rebuilt.
pub const FRESH_EVERY: u64 = 1000;

/// The paper config at dimension `dim` (Top-k at k = d/5), plus a PD-SGD row.
pub fn plan(dim: u64) -> Plan {
    let mut c = Config::paper();
    c.problem.dim = Some(dim);
    let k = (dim / 5).max(1);
    for e in &mut c.experiments {
        if let Some(CompressorSpec::TopK { k: top }) = &mut e.compressor {
            *top = k;
        }
    }
    let mut pd = c.experiments[2].clone();
    pd.name = "PD-SGD".into();
    pd.algorithm = AlgorithmKind::PdSgd;
    pd.compressor = None;
    pd.alpha_x = None;
    c.experiments.push(pd);
    Plan::resolve(c).expect("valid")
}

/// Agent 0 of `plan` running `spec`, stepped one round at a time.
pub struct Stepper<'a> {
    plan: &'a Plan,
    spec: &'a ExperimentSpec,
    agent: Agent,
    out: Vec<u8>,
    msg: Vec<u8>,
    deg: usize,
}

impl std::fmt::Debug for Stepper<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stepper")
            .field("spec", &self.spec.name)
            .finish()
    }
}

impl<'a> Stepper<'a> {
    /// A fresh agent, and a realistic neighbour message: its own round-0 one.
    pub fn new(plan: &'a Plan, spec: &'a ExperimentSpec) -> Self {
        let mut agent = Self::agent(plan, spec);
        let mut out = vec![0u8; agent.payload_len()];
        agent.compute_gradient();
        agent.encode(&mut out).expect("encode");
        let msg = out.clone();
        Self {
            plan,
            spec,
            agent: Self::agent(plan, spec),
            out,
            msg,
            deg: plan.graph.degree(0),
        }
    }

    fn agent(plan: &Plan, spec: &ExperimentSpec) -> Agent {
        Agent::new(AgentSetup {
            id: 0,
            graph: &plan.graph,
            spec,
            local: plan.local_problem(0),
            x0: &plan.initial_point(0),
            oracle: plan.problem.oracle,
            seed: 1,
            wire: plan.config.wire_float,
            changing_graph: false,
        })
        .expect("agent")
    }

    /// One round (a fresh agent every [`FRESH_EVERY`] rounds).
    pub fn round(&mut self) -> Result<(), String> {
        if self.agent.round() >= FRESH_EVERY {
            self.agent = Self::agent(self.plan, self.spec);
        }
        let a = &mut self.agent;
        a.compute_gradient();
        a.encode(&mut self.out)
            .map_err(|e| format!("encode: {e}"))?;
        for slot in 0..self.deg {
            a.absorb(slot, black_box(&self.msg))
                .map_err(|e| format!("absorb: {e}"))?;
        }
        a.finish_round().map_err(|e| format!("step: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_step_bench_runs_as_long_as_criterion_likes() {
        // past round 18,940, where the d = 10 bench used to overflow
        let plan = plan(10);
        for spec in &plan.experiments {
            let mut s = Stepper::new(&plan, spec);
            for r in 0..25_000 {
                if let Err(e) = s.round() {
                    panic!("{} failed at round {r}: {e}", spec.name);
                }
            }
        }
    }
}
