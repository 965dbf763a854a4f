//! `[network]` resolved into the link model's [`Network`].

use super::error::{ConfigError, invalid};
use super::schema::{ComputeName, NetworkConfig};
use crate::graph::Graph;
use crate::links::{Compute, Link, Network};
use std::collections::BTreeMap;

/// Largest latency, jitter or computation time: an hour, in µs (keeps
/// every modelled time far inside u64 nanoseconds).
const MAX_US: f64 = 3.6e9;

pub(super) fn micros(key: &str, v: f64) -> Result<u64, ConfigError> {
    if v.is_finite() && (0.0..=MAX_US).contains(&v) {
        Ok((v * 1e3).round() as u64)
    } else {
        Err(invalid(
            key,
            format!("must be a number of µs in [0, 3.6e9], got {v}"),
        ))
    }
}

fn bandwidth(key: &str, v: f64) -> Result<f64, ConfigError> {
    // at least 1 bit/s, so a modelled time stays inside u64 nanoseconds
    if v.is_finite() && (1e-6..=1e9).contains(&v) {
        Ok(v * 1e6)
    } else {
        Err(invalid(
            key,
            format!("must be a positive number of Mbit/s in [1e-6, 1e9], got {v}"),
        ))
    }
}

/// Checks every key of `net` against `graph` and builds the model.
pub(super) fn resolve(
    net: &NetworkConfig,
    graph: &Graph,
    seed: u64,
) -> Result<Network, ConfigError> {
    let default = Link {
        bandwidth_bps: bandwidth("network.bandwidth_mbps", net.bandwidth_mbps)?,
        latency_ns: micros("network.latency_us", net.latency_us)?,
        jitter_ns: micros("network.jitter_us", net.jitter_us)?,
    };
    let compute = match (net.compute, net.compute_us) {
        (Some(ComputeName::Measured), Some(_)) => {
            return Err(invalid(
                "network.compute_us",
                "give either compute = \"measured\" or compute_us, not both",
            ));
        }
        (_, Some(us)) => Compute::Fixed(micros("network.compute_us", us)?),
        (_, None) => Compute::Measured,
    };
    let mut overrides = BTreeMap::new();
    for (k, l) in net.links.iter().enumerate() {
        let key = |f: &str| format!("network.link[{k}].{f}");
        let [a, b] = l.between;
        let n = graph.len() as u64;
        if a >= n || b >= n || a == b || !graph.neighbors(a as usize).contains(&(b as usize)) {
            return Err(invalid(
                key("between"),
                format!("[{a}, {b}] is not an edge of the graph"),
            ));
        }
        let (a, b) = (a as usize, b as usize);
        let link = Link {
            bandwidth_bps: match l.bandwidth_mbps {
                Some(v) => bandwidth(&key("bandwidth_mbps"), v)?,
                None => default.bandwidth_bps,
            },
            latency_ns: match l.latency_us {
                Some(v) => micros(&key("latency_us"), v)?,
                None => default.latency_ns,
            },
            jitter_ns: match l.jitter_us {
                Some(v) => micros(&key("jitter_us"), v)?,
                None => default.jitter_ns,
            },
        };
        let mut set = |from: usize, to: usize| {
            if overrides.insert((from, to), link).is_some() {
                Err(invalid(
                    key("between"),
                    format!("the link {from} -> {to} is overridden twice"),
                ))
            } else {
                Ok(())
            }
        };
        set(a, b)?;
        if !l.directed {
            set(b, a)?;
        }
    }
    Ok(Network {
        medium: net.medium,
        default,
        overrides,
        compute,
        seed,
    })
}
