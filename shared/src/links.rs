//! The link model: when a message sent on a modelled network arrives.
//!
//! Pure code, no clock and no I/O: both engines call it, the in-process
//! engine on its modelled clock, the process runtime on `CLOCK_MONOTONIC`
//! (nanoseconds either way). A message of `B` wire bytes sent at `s` on
//! the link `j → i`:
//!
//! ```text
//! start   = max(s, when the link is free)
//! done    = start + 8B / bandwidth        (the link is busy until done)
//! arrival = done + latency + jitter       (jitter uniform in [0, jitter))
//! ```
//!
//! With [`Medium::SharedUplink`] the sender's copies to its neighbours
//! queue one after another, in neighbour order, on one uplink; with
//! [`Medium::Broadcast`] one transmission reaches every neighbour. The
//! jitter of a message is a keyed draw of (seed, sender, receiver, round,
//! experiment), so any receiver can compute it.
//!
//! The state of a sender's links ([`SenderLinks`]) is a function of what
//! that sender sent, in order: its send times and sizes, and, for the
//! shared uplink, its neighbour order. Every neighbour receives every one
//! of those messages, so a receiver replays the sender's state from the
//! headers it already has and computes its own arrival exactly
//! (docs/links.md).

use crate::rng::{Purpose, draw};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How an agent's messages share the medium.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Medium {
    /// Every directed link is its own queue.
    #[default]
    PointToPoint,
    /// An agent's copies to its neighbours queue on one uplink.
    SharedUplink,
    /// One transmission per message reaches every neighbour (radio).
    Broadcast,
}

impl Medium {
    /// Its name in configs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Medium::PointToPoint => "point-to-point",
            Medium::SharedUplink => "shared-uplink",
            Medium::Broadcast => "broadcast",
        }
    }
}

/// One directed link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Link {
    /// Bits per second (finite, positive).
    pub bandwidth_bps: f64,
    /// One-way propagation delay, ns.
    pub latency_ns: u64,
    /// Jitter bound, ns: each message adds a draw in `[0, jitter_ns)`.
    pub jitter_ns: u64,
}

impl Link {
    /// Nanoseconds to put `bytes` on this link, rounded up (a modelled
    /// bound is never undercut by rounding).
    pub fn transmit_ns(&self, bytes: u64) -> u64 {
        transmit_ns(bytes, self.bandwidth_bps)
    }
}

fn transmit_ns(bytes: u64, bps: f64) -> u64 {
    (bytes as f64 * 8.0 * 1e9 / bps).ceil() as u64
}

/// How long an agent's computation takes on the in-process engine's
/// modelled clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Compute {
    /// The agent's measured gradient, encode, decode and step time.
    Measured,
    /// A fixed time per round, ns (deterministic on every machine).
    Fixed(u64),
}

/// The resolved `[network]`: every directed link of a graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// The medium.
    pub medium: Medium,
    /// Every link not overridden.
    pub default: Link,
    /// Overrides per directed link `(from, to)`.
    pub overrides: BTreeMap<(usize, usize), Link>,
    /// The in-process engine's computation time.
    pub compute: Compute,
    /// Seed of the jitter draws.
    pub seed: u64,
}

/// When one message is on one link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Delivery {
    /// Transmission starts.
    pub start_ns: u64,
    /// Transmission ends; the link (or uplink) is free again.
    pub done_ns: u64,
    /// The receiver holds the message.
    pub arrival_ns: u64,
}

impl Network {
    /// The link `from → to`.
    pub fn link(&self, from: usize, to: usize) -> Link {
        self.overrides
            .get(&(from, to))
            .copied()
            .unwrap_or(self.default)
    }

    /// The longest one round's messages of `bytes` wire bytes can take on
    /// an idle network of `graph`: over every directed link, a full
    /// uplink (or the broadcast's slowest rate) plus latency and jitter.
    pub fn round_bound_ns(&self, graph: &crate::graph::Graph, bytes: u64) -> u64 {
        (0..graph.len())
            .flat_map(|j| graph.neighbors(j).iter().map(move |&i| (j, i)))
            .map(|(j, i)| {
                let l = self.link(j, i);
                let slowest = graph
                    .neighbors(j)
                    .iter()
                    .map(|&k| self.link(j, k).bandwidth_bps)
                    .fold(f64::INFINITY, f64::min);
                let deg = graph.degree(j) as u64;
                transmit_ns(bytes, slowest).saturating_mul(deg) + l.latency_ns + l.jitter_ns
            })
            .max()
            .unwrap_or(0)
    }

    /// The busiest transmitter of `graph` when every agent sends
    /// `messages` messages of `bytes` wire bytes to all its neighbours:
    /// `(from, to, busy ns)`, `to` = `from` for a shared uplink or a
    /// broadcast (one transmitter per agent). Ties go to the first.
    pub fn busiest(
        &self,
        graph: &crate::graph::Graph,
        bytes: u64,
        messages: u64,
    ) -> Option<(usize, usize, u64)> {
        let mut best: Option<(usize, usize, u64)> = None;
        let mut see = |from, to, busy: u64| {
            if best.is_none_or(|(_, _, b)| busy > b) {
                best = Some((from, to, busy));
            }
        };
        for j in 0..graph.len() {
            let nb = graph.neighbors(j);
            let tx = |i: usize| self.link(j, i).transmit_ns(bytes);
            match self.medium {
                Medium::PointToPoint => {
                    for &i in nb {
                        see(j, i, tx(i).saturating_mul(messages));
                    }
                }
                Medium::SharedUplink => {
                    let per: u64 = nb.iter().map(|&i| tx(i)).sum();
                    see(j, j, per.saturating_mul(messages));
                }
                Medium::Broadcast => {
                    let bps = nb
                        .iter()
                        .map(|&i| self.link(j, i).bandwidth_bps)
                        .fold(f64::INFINITY, f64::min);
                    if bps.is_finite() {
                        see(j, j, transmit_ns(bytes, bps).saturating_mul(messages));
                    }
                }
            }
        }
        best
    }

    /// The links of `sender` to its sorted `neighbors`, idle, for
    /// `experiment`.
    pub fn sender(&self, sender: usize, neighbors: &[usize], experiment: usize) -> SenderLinks {
        SenderLinks {
            medium: self.medium,
            seed: self.seed,
            sender,
            experiment: experiment as u64,
            receivers: neighbors.to_vec(),
            links: neighbors.iter().map(|&i| self.link(sender, i)).collect(),
            free_ns: vec![0; neighbors.len()],
        }
    }
}

/// The state of one sender's outgoing links.
#[derive(Debug, Clone, PartialEq)]
pub struct SenderLinks {
    medium: Medium,
    seed: u64,
    sender: usize,
    experiment: u64,
    receivers: Vec<usize>,
    links: Vec<Link>,
    /// Per link (point-to-point), or `[0]` for the one uplink.
    free_ns: Vec<u64>,
}

impl SenderLinks {
    /// The sender's neighbours, in the order its copies queue.
    pub fn receivers(&self) -> &[usize] {
        &self.receivers
    }

    /// Models one message of `bytes` wire bytes (header included) sent at
    /// `send_ns` in `round` to the receivers whose slot `active` admits,
    /// calling `each(slot, delivery)` for each, in neighbour order.
    /// Inactive receivers take no link time (a link that is down, an
    /// agent that skips a neighbour).
    pub fn send(
        &mut self,
        round: u64,
        send_ns: u64,
        bytes: u64,
        active: impl Fn(usize) -> bool,
        mut each: impl FnMut(usize, Delivery),
    ) {
        let Self {
            medium,
            seed,
            sender,
            experiment,
            receivers,
            links,
            free_ns,
        } = self;
        let n = receivers.len();
        let jitter = |slot: usize| {
            let j = links[slot].jitter_ns;
            if j == 0 {
                return 0;
            }
            let key = [receivers[slot] as u64, round, *experiment];
            let u = draw(*seed, *sender as u64, Purpose::LinkJitter, &key);
            ((u * j as f64) as u64).min(j - 1)
        };
        let deliver = |slot: usize, start_ns: u64, done_ns: u64| Delivery {
            start_ns,
            done_ns,
            arrival_ns: done_ns + links[slot].latency_ns + jitter(slot),
        };
        match *medium {
            Medium::PointToPoint => {
                for slot in (0..n).filter(|&s| active(s)) {
                    let start = send_ns.max(free_ns[slot]);
                    let done = start + links[slot].transmit_ns(bytes);
                    free_ns[slot] = done;
                    each(slot, deliver(slot, start, done));
                }
            }
            Medium::SharedUplink => {
                let mut free = free_ns[0];
                for slot in (0..n).filter(|&s| active(s)) {
                    let start = send_ns.max(free);
                    let done = start + links[slot].transmit_ns(bytes);
                    free = done;
                    each(slot, deliver(slot, start, done));
                }
                free_ns[0] = free;
            }
            Medium::Broadcast => {
                // one transmission every receiver can follow: at the rate
                // of the slowest active link
                let bps = (0..n)
                    .filter(|&s| active(s))
                    .map(|s| links[s].bandwidth_bps)
                    .fold(f64::INFINITY, f64::min);
                if bps.is_infinite() {
                    return;
                }
                let start = send_ns.max(free_ns[0]);
                let done = start + transmit_ns(bytes, bps);
                free_ns[0] = done;
                for slot in (0..n).filter(|&s| active(s)) {
                    each(slot, deliver(slot, start, done));
                }
            }
        }
    }
}

/// A receiver's replay of its neighbours' links: the arrival of each of
/// their messages at this receiver.
#[derive(Debug, Clone, PartialEq)]
pub struct Incoming {
    /// Per neighbour slot: that neighbour's links, and this receiver's
    /// slot among its receivers.
    senders: Vec<(SenderLinks, usize)>,
}

impl Incoming {
    /// The links into `receiver` from its sorted `neighbors`, whose own
    /// sorted neighbour lists `neighbors_of` gives, for `experiment`.
    pub fn new<'g>(
        net: &Network,
        receiver: usize,
        neighbors: &[usize],
        neighbors_of: impl Fn(usize) -> &'g [usize],
        experiment: usize,
    ) -> Self {
        let senders = neighbors
            .iter()
            .map(|&j| {
                let theirs = neighbors_of(j);
                let me = theirs
                    .iter()
                    .position(|&x| x == receiver)
                    .expect("the graph is undirected");
                (net.sender(j, theirs, experiment), me)
            })
            .collect();
        Self { senders }
    }

    /// The arrival at this receiver of the message of `bytes` wire bytes
    /// that neighbour `slot` sent at `send_ns` in `round` (to every one of
    /// its neighbours). Call once per message, in the order sent.
    pub fn arrival(&mut self, slot: usize, round: u64, send_ns: u64, bytes: u64) -> u64 {
        let (links, me) = &mut self.senders[slot];
        let me = *me;
        let mut at = send_ns;
        links.send(
            round,
            send_ns,
            bytes,
            |_| true,
            |s, d| {
                if s == me {
                    at = d.arrival_ns;
                }
            },
        );
        at
    }
}

#[cfg(test)]
mod tests;
