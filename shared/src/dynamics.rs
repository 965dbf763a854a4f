//! Networks that change: which edges are up in a round (a time-varying
//! graph and link outages) and how much longer a straggler's round takes.
//!
//! Everything here is a pure function of `(seed, round, agent or edge)`:
//! every agent of either engine derives the same round graph and the same
//! delays on its own, so no coordination message is needed. The draws do
//! not depend on the experiment, so every experiment of a run meets the
//! same network.

use crate::graph::Graph;
use crate::rng::{self, Purpose};

/// Which edges of the base graph a round may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Topology {
    /// Every edge, every round.
    Static,
    /// Round `k`: agent `i` and `i XOR 2^(k mod log2 n)` only.
    OnePeerHypercube,
    /// Round `k`: a random maximal matching of the base graph.
    RandomMatching,
    /// Round `k`: each edge up with this probability, independently.
    RandomEdges {
        /// In `[0, 1]`.
        probability: f64,
    },
}

/// An edge that is down in some rounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outage {
    /// The smaller agent.
    pub a: usize,
    /// The larger agent.
    pub b: usize,
    /// First round of the window.
    pub from: u64,
    /// End of the window (exclusive; `u64::MAX`: the whole run).
    pub to: u64,
    /// Down every this many rounds of the window, from `from` (1: all).
    pub every: u64,
}

impl Outage {
    /// Whether the edge is down in `round`.
    pub fn down_in(&self, round: u64) -> bool {
        (self.from..self.to).contains(&round) && (round - self.from).is_multiple_of(self.every)
    }
}

/// A straggler's delay added to each round, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Delay {
    /// None.
    Zero,
    /// The same every round.
    Constant(u64),
    /// Uniform in `[min, max)`.
    Uniform {
        /// ns.
        min: u64,
        /// ns.
        max: u64,
    },
    /// Exponential with this mean.
    Exponential {
        /// ns.
        mean: u64,
    },
}

/// A slow agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Straggler {
    /// Its computation takes this many times longer (at least 1).
    pub slowdown: f64,
    /// Added to each round.
    pub delay: Delay,
}

/// Longest straggler delay of one round, ns (an hour): keeps every sum of
/// round times far inside u64.
pub const MAX_DELAY_NS: u64 = 3_600_000_000_000;

/// The resolved `[dynamics]` and `[graph] time_varying` of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    /// The time-varying graph.
    pub topology: Topology,
    /// Outages, in config order.
    pub outages: Vec<Outage>,
    /// One entry per agent: `Some` for a straggler.
    pub stragglers: Vec<Option<Straggler>>,
    /// The run's seed.
    pub seed: u64,
}

impl Dynamics {
    /// Whether a round's graph can differ from the base graph.
    pub fn changes_graph(&self) -> bool {
        self.topology != Topology::Static || !self.outages.is_empty()
    }

    /// How the graph changes, in words (`None` on a fixed graph): the
    /// time-varying topology, then the outages.
    pub fn graph_changes(&self) -> Option<String> {
        let mut parts = Vec::new();
        match self.topology {
            Topology::Static => {}
            Topology::OnePeerHypercube => parts.push("one-peer hypercube".to_string()),
            Topology::RandomMatching => parts.push("a random matching each round".to_string()),
            Topology::RandomEdges { probability } => {
                parts.push(format!("each edge up with probability {probability}"))
            }
        }
        match self.outages.len() {
            0 => {}
            1 => parts.push("1 link outage".to_string()),
            k => parts.push(format!("{k} link outages")),
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// The stragglers, in agent order.
    pub fn straggler_agents(&self) -> Vec<usize> {
        (0..self.stragglers.len())
            .filter(|&i| self.stragglers[i].is_some())
            .collect()
    }

    /// Extra time of `agent`'s round `round` whose computation took
    /// `compute_ns`: `(slowdown − 1) · compute_ns` plus its delay, ns.
    pub fn straggler_extra_ns(&self, agent: usize, round: u64, compute_ns: u64) -> u64 {
        let Some(s) = self.stragglers.get(agent).copied().flatten() else {
            return 0;
        };
        let slow = ((s.slowdown - 1.0) * compute_ns as f64).round();
        let u = || rng::draw(self.seed, agent as u64, Purpose::StragglerDelay, &[round]);
        let delay = match s.delay {
            Delay::Zero => 0.0,
            Delay::Constant(v) => v as f64,
            Delay::Uniform { min, max } => min as f64 + u() * (max - min) as f64,
            // 1 − u is in (0, 1]: the logarithm is finite
            Delay::Exponential { mean } => -(mean as f64) * (1.0 - u()).ln(),
        };
        ((slow + delay.round()) as u64).min(MAX_DELAY_NS)
    }

    /// A bound on any straggler's delay of one round, ns, for deadlines:
    /// a constant's value, a uniform's maximum, 20 means of an exponential
    /// (exceeded with probability `e^-20`, about 2·10^-9 a round).
    pub fn straggler_delay_bound_ns(&self) -> u64 {
        self.stragglers
            .iter()
            .flatten()
            .map(|s| match s.delay {
                Delay::Zero => 0,
                Delay::Constant(v) => v,
                Delay::Uniform { max, .. } => max,
                Delay::Exponential { mean } => mean.saturating_mul(20),
            })
            .max()
            .unwrap_or(0)
            .min(MAX_DELAY_NS)
    }

    fn outage_down(&self, a: usize, b: usize, round: u64) -> bool {
        let (a, b) = (a.min(b), a.max(b));
        self.outages
            .iter()
            .any(|o| o.a == a && o.b == b && o.down_in(round))
    }

    fn edge_draw(&self, a: usize, b: usize, round: u64) -> f64 {
        let (a, b) = (a.min(b), a.max(b));
        rng::draw(self.seed, a as u64, Purpose::Topology, &[round, b as u64])
    }
}

/// The graph of one round: the base graph's edges that the topology
/// selects and no outage takes down. Its buffers are reused from round to
/// round, so deriving a round does not allocate after the first.
#[derive(Debug, Clone, Default)]
pub struct RoundGraph {
    neighbors: Vec<Vec<usize>>,
    /// `(priority, a, b)` of the random matching.
    order: Vec<(f64, usize, usize)>,
    matched: Vec<bool>,
    edges: usize,
}

impl RoundGraph {
    /// Empty; [`RoundGraph::derive`] fills it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes this round `round`'s graph of `base` under `dynamics`.
    pub fn derive(&mut self, base: &Graph, dynamics: &Dynamics, round: u64) {
        let n = base.len();
        self.neighbors.resize_with(n, Vec::new);
        self.neighbors.iter_mut().for_each(Vec::clear);
        self.edges = 0;
        match dynamics.topology {
            Topology::RandomMatching => self.match_randomly(base, dynamics, round),
            Topology::Static | Topology::OnePeerHypercube | Topology::RandomEdges { .. } => {
                let bit = n.trailing_zeros().max(1) as u64;
                for a in 0..n {
                    for &b in base.neighbors(a) {
                        if a >= b {
                            continue;
                        }
                        let selected = match dynamics.topology {
                            Topology::OnePeerHypercube => a ^ b == 1usize << (round % bit) as u32,
                            Topology::RandomEdges { probability } => {
                                dynamics.edge_draw(a, b, round) < probability
                            }
                            _ => true,
                        };
                        if selected && !dynamics.outage_down(a, b, round) {
                            self.link(a, b);
                        }
                    }
                }
            }
        }
        // lists stay sorted: reductions run in neighbour order
        self.neighbors.iter_mut().for_each(|l| l.sort_unstable());
    }

    /// A maximal matching, greedy over the edges in a keyed random order;
    /// a matched edge that is down leaves its two agents alone that round.
    fn match_randomly(&mut self, base: &Graph, dynamics: &Dynamics, round: u64) {
        self.order.clear();
        for a in 0..base.len() {
            for &b in base.neighbors(a) {
                if a < b {
                    self.order.push((dynamics.edge_draw(a, b, round), a, b));
                }
            }
        }
        self.order
            .sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        self.matched.clear();
        self.matched.resize(base.len(), false);
        for k in 0..self.order.len() {
            let (_, a, b) = self.order[k];
            if !self.matched[a] && !self.matched[b] {
                self.matched[a] = true;
                self.matched[b] = true;
                if !dynamics.outage_down(a, b, round) {
                    self.link(a, b);
                }
            }
        }
    }

    fn link(&mut self, a: usize, b: usize) {
        self.neighbors[a].push(b);
        self.neighbors[b].push(a);
        self.edges += 1;
    }

    /// Sorted neighbours of `i` this round.
    pub fn neighbors(&self, i: usize) -> &[usize] {
        &self.neighbors[i]
    }

    /// Degree of `i` this round.
    pub fn degree(&self, i: usize) -> usize {
        self.neighbors[i].len()
    }

    /// Edges up this round.
    pub fn edge_count(&self) -> usize {
        self.edges
    }

    /// Whether edge `a-b` is up this round.
    pub fn has_edge(&self, a: usize, b: usize) -> bool {
        self.neighbors[a].binary_search(&b).is_ok()
    }

    /// Metropolis–Hastings weight `1 / (1 + max(d_i, d_j))` of edge `i-j`
    /// with this round's degrees.
    pub fn metropolis_weight(&self, i: usize, j: usize) -> f64 {
        1.0 / (1.0 + self.degree(i).max(self.degree(j)) as f64)
    }
}

#[cfg(test)]
mod tests;
