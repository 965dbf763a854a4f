//! `[dynamics]` and `[graph] time_varying` resolved into [`Dynamics`].

use super::network::micros;
use super::schema::{Config, DelayConfig, TimeVaryingConfig, TimeVaryingName};
use super::{ConfigError, invalid};
use crate::dynamics::{Delay, Dynamics, Outage, Straggler, Topology};
use crate::graph::Graph;

/// Checks every key against `graph`; `None` when the config asks for no
/// dynamics at all, so a plain run is exactly what it was.
pub(super) fn resolve(c: &Config, graph: &Graph) -> Result<Option<Dynamics>, ConfigError> {
    let topology = match c.graph.time_varying {
        None => Topology::Static,
        Some(tv) => topology(tv, graph)?,
    };
    let n = graph.len();
    let mut outages = Vec::new();
    let mut stragglers = vec![None; n];
    let mut any = topology != Topology::Static;
    if let Some(d) = &c.dynamics {
        for (k, s) in d.straggler.iter().enumerate() {
            let key = |f: &str| format!("dynamics.straggler[{k}].{f}");
            if s.agent >= n as u64 {
                return Err(invalid(
                    key("agent"),
                    format!("agent {} is not in 0..{n}", s.agent),
                ));
            }
            if !(s.slowdown.is_finite() && (1.0..=1e6).contains(&s.slowdown)) {
                return Err(invalid(
                    key("slowdown"),
                    format!("must be a number in [1, 1e6], got {}", s.slowdown),
                ));
            }
            let delay = match s.delay_us {
                None => Delay::Zero,
                Some(DelayConfig::Constant { value }) => {
                    Delay::Constant(micros(&key("delay_us.value"), value)?)
                }
                Some(DelayConfig::Uniform { min, max }) => {
                    let lo = micros(&key("delay_us.min"), min)?;
                    let hi = micros(&key("delay_us.max"), max)?;
                    if lo > hi {
                        return Err(invalid(
                            key("delay_us.max"),
                            format!("must be at least min ({min}), got {max}"),
                        ));
                    }
                    Delay::Uniform { min: lo, max: hi }
                }
                Some(DelayConfig::Exponential { mean }) => Delay::Exponential {
                    mean: micros(&key("delay_us.mean"), mean)?,
                },
            };
            let slot = &mut stragglers[s.agent as usize];
            if slot.is_some() {
                return Err(invalid(
                    key("agent"),
                    format!("agent {} is a straggler twice", s.agent),
                ));
            }
            *slot = Some(Straggler {
                slowdown: s.slowdown,
                delay,
            });
            any = true;
        }
        for (k, l) in d.link_down.iter().enumerate() {
            let key = |f: &str| format!("dynamics.link_down[{k}].{f}");
            let [a, b] = l.between;
            if a >= n as u64
                || b >= n as u64
                || !graph.neighbors(a as usize).contains(&(b as usize))
            {
                return Err(invalid(
                    key("between"),
                    format!("[{a}, {b}] is not an edge of the graph"),
                ));
            }
            let (from, to) = match l.rounds {
                None => (0, u64::MAX),
                Some([from, to]) if from < to => (from, to),
                Some([from, to]) => {
                    return Err(invalid(
                        key("rounds"),
                        format!("[from, to) must have from < to, got [{from}, {to}]"),
                    ));
                }
            };
            let every = match l.every {
                None => 1,
                Some(0) => return Err(invalid(key("every"), "must be at least 1")),
                Some(p) => p,
            };
            if l.rounds.is_none() && l.every.is_none() {
                return Err(invalid(
                    key("rounds"),
                    "give rounds = [from, to), every = P, or both (a link down for the whole run is not an edge of the graph)",
                ));
            }
            let (a, b) = (a.min(b) as usize, a.max(b) as usize);
            outages.push(Outage {
                a,
                b,
                from,
                to,
                every,
            });
            any = true;
        }
    }
    Ok(any.then_some(Dynamics {
        topology,
        outages,
        stragglers,
        seed: c.seed,
    }))
}

fn topology(tv: TimeVaryingConfig, graph: &Graph) -> Result<Topology, ConfigError> {
    const KEY: &str = "graph.time_varying";
    let n = graph.len();
    Ok(match tv {
        TimeVaryingConfig::Named(TimeVaryingName::OnePeerHypercube) => {
            if !n.is_power_of_two() {
                return Err(invalid(
                    KEY,
                    format!("\"one-peer-hypercube\" needs a power of two agents, got {n}"),
                ));
            }
            for a in 0..n {
                for j in 0..n.trailing_zeros() {
                    let b = a ^ (1 << j);
                    if !graph.neighbors(a).contains(&b) {
                        return Err(invalid(
                            KEY,
                            format!(
                                "\"one-peer-hypercube\" uses the edge {}-{}, which the graph lacks (kind = \"hypercube\" has every one)",
                                a.min(b),
                                a.max(b)
                            ),
                        ));
                    }
                }
            }
            Topology::OnePeerHypercube
        }
        TimeVaryingConfig::Named(TimeVaryingName::RandomMatching) => Topology::RandomMatching,
        TimeVaryingConfig::Random { edge_probability } => {
            if !(0.0..=1.0).contains(&edge_probability) {
                return Err(invalid(
                    format!("{KEY}.edge_probability"),
                    format!("must be in [0, 1], got {edge_probability}"),
                ));
            }
            Topology::RandomEdges {
                probability: edge_probability,
            }
        }
    })
}
