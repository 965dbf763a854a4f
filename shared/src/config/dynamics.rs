//! `[dynamics]` and `[graph] time_varying` resolved into [`Dynamics`].

use super::error::{ConfigError, invalid};
use super::network::micros;
use super::schema::{
    Config, DelayConfig, DynamicsConfig, LinkDownConfig, StragglerConfig, TimeVaryingConfig,
    TimeVaryingName,
};
use crate::dynamics::{Delay, Dynamics, Outage, Straggler, Topology};
use crate::graph::Graph;

/// Checks every key against `graph`; `None` when the config asks for no
/// dynamics at all, so a plain run is exactly what it was.
pub(super) fn resolve(c: &Config, graph: &Graph) -> Result<Option<Dynamics>, ConfigError> {
    let topology = match c.graph.time_varying {
        None => Topology::Static,
        Some(tv) => topology(tv, graph)?,
    };
    let empty = DynamicsConfig::default();
    let d = c.dynamics.as_ref().unwrap_or(&empty);
    let stragglers = stragglers(&d.straggler, graph.len())?;
    let outages = d
        .link_down
        .iter()
        .enumerate()
        .map(|(k, l)| outage(k, l, graph))
        .collect::<Result<Vec<_>, _>>()?;
    let any = topology != Topology::Static || !d.straggler.is_empty() || !outages.is_empty();
    Ok(any.then_some(Dynamics {
        topology,
        outages,
        stragglers,
        seed: c.seed,
    }))
}

/// Each agent's straggling, if any: an agent at most once.
fn stragglers(
    configs: &[StragglerConfig],
    n: usize,
) -> Result<Vec<Option<Straggler>>, ConfigError> {
    let mut stragglers = vec![None; n];
    for (k, s) in configs.iter().enumerate() {
        let straggler = straggler(k, s, n)?;
        let slot = &mut stragglers[s.agent as usize];
        if slot.is_some() {
            return Err(invalid(
                format!("dynamics.straggler[{k}].agent"),
                format!("agent {} is a straggler twice", s.agent),
            ));
        }
        *slot = Some(straggler);
    }
    Ok(stragglers)
}

fn straggler(k: usize, s: &StragglerConfig, n: usize) -> Result<Straggler, ConfigError> {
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
        Some(d) => delay(&key("delay_us"), d)?,
    };
    Ok(Straggler {
        slowdown: s.slowdown,
        delay,
    })
}

/// A straggler's extra time per round, µs; `key` is its `delay_us`.
fn delay(key: &str, d: DelayConfig) -> Result<Delay, ConfigError> {
    let at = |f: &str| format!("{key}.{f}");
    Ok(match d {
        DelayConfig::Constant { value } => Delay::Constant(micros(&at("value"), value)?),
        DelayConfig::Uniform { min, max } => {
            let lo = micros(&at("min"), min)?;
            let hi = micros(&at("max"), max)?;
            if lo > hi {
                return Err(invalid(
                    at("max"),
                    format!("must be at least min ({min}), got {max}"),
                ));
            }
            Delay::Uniform { min: lo, max: hi }
        }
        DelayConfig::Exponential { mean } => Delay::Exponential {
            mean: micros(&at("mean"), mean)?,
        },
    })
}

/// One edge down: in rounds `[from, to)`, every `every`-th round, or both.
fn outage(k: usize, l: &LinkDownConfig, graph: &Graph) -> Result<Outage, ConfigError> {
    let key = |f: &str| format!("dynamics.link_down[{k}].{f}");
    let n = graph.len() as u64;
    let [a, b] = l.between;
    if a >= n || b >= n || !graph.neighbors(a as usize).contains(&(b as usize)) {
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
    Ok(Outage {
        a: a.min(b) as usize,
        b: a.max(b) as usize,
        from,
        to,
        every,
    })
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
