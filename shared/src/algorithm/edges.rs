//! An agent's view of a graph that changes from round to round.
//!
//! A down edge carries nothing in that round: neither end sends to the
//! other, neither waits, and the round's mixing leaves the edge out (DSGD,
//! Choco-SGD, LEAD, BEER, C-GT: the Metropolis weights of the round's
//! graph; CP-SGD and PD-SGD: the round's Laplacian). A round without
//! messages (LEAD's round 0, SPARQ-SGD between synchronizations) has no
//! edge up and misses nothing.
//!
//! Every rule with references sends increments against references that
//! both ends track (CP-SGD's `x^c`, Choco's `x̂`, LEAD's `h`, BEER's `h`
//! and `s`, C-GT's `h^x` and `h^y`; `copies::Copies`). If the receiver simply
//! missed an increment, its copy would drift from the sender's for good and
//! the dual sums (CP-SGD, LEAD) or the trackers' means (BEER, C-GT) would
//! be lost. So every edge has its own references: while the edge has been up in every round they coincide with
//! the agent's shared ones (one encode, one message for all such
//! neighbours: a fixed graph is exactly the static algorithm); in the first
//! round the edge misses, both ends split it off (its copies start as the
//! shared references before that round's update) and from then on the
//! edge's messages are its own: `C(x_i − x^c_{i→j})`, encoded for that
//! neighbour alone. Both ends therefore always hold the same copies, and
//! every mixing term is written edge-wise (CP-SGD's Laplacian
//! `Σ_{j up} (x̂_{i→j} − x̂_{j→i})`, the others' `copies::Copies::mixing_row`), which is
//! antisymmetric over each edge: the dual sums stay exactly zero.

use crate::dynamics::RoundGraph;

mod copies;
pub(super) use copies::{Copies, Mixing, Shape, Side, Tracked, Whose};

/// Round `t` as the step sees it.
#[derive(Debug, Clone, Copy)]
pub struct RoundView<'a> {
    /// Per slot: the edge is up this round.
    pub up: &'a [bool],
    /// Per slot: the edge has split off (its own copies).
    pub split: &'a [bool],
    /// Per slot: Metropolis weight with this round's degrees (0 if down).
    pub weights: &'a [f64],
    /// `1 − Σ` of `weights`.
    pub self_weight: f64,
}

impl RoundView<'_> {
    /// Slots whose edge is up, in slot order.
    pub fn up_slots(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.up.len()).filter(|&s| self.up[s])
    }
}

/// The per-round state an agent keeps on a changing graph.
#[derive(Debug, Clone)]
pub(super) struct RoundState {
    neighbors: Vec<usize>,
    per_edge: bool,
    up: Vec<bool>,
    split: Vec<bool>,
    weights: Vec<f64>,
    self_weight: f64,
    edge_targets: Vec<usize>,
    shared: bool,
    /// The rule's message of this round is computed.
    pub(super) prepared: bool,
}

impl RoundState {
    pub(super) fn new(neighbors: &[usize], per_edge: bool) -> Self {
        let n = neighbors.len();
        Self {
            neighbors: neighbors.to_vec(),
            per_edge,
            up: vec![true; n],
            split: vec![false; n],
            weights: vec![0.0; n],
            self_weight: 1.0,
            edge_targets: Vec::with_capacity(n),
            shared: true,
            prepared: false,
        }
    }

    /// Takes round `graph` for agent `id`; splits the edges of a per-edge
    /// `rule` that miss their first round. A round that `talks` not has no
    /// edge up and splits none: no message is missed in it.
    pub(super) fn enter(
        &mut self,
        id: usize,
        graph: &RoundGraph,
        talks: bool,
        rule: &mut dyn super::Rule,
    ) {
        self.edge_targets.clear();
        self.shared = false;
        self.prepared = false;
        let mut sum = 0.0;
        for (s, &j) in self.neighbors.iter().enumerate() {
            let up = talks && graph.has_edge(id, j);
            self.up[s] = up;
            if talks && !up && self.per_edge && !self.split[s] {
                self.split[s] = true;
                rule.split(s);
            }
            self.weights[s] = if up {
                graph.metropolis_weight(id, j)
            } else {
                0.0
            };
            sum += self.weights[s];
            if up {
                if self.split[s] {
                    self.edge_targets.push(s);
                } else {
                    self.shared = true;
                }
            }
        }
        self.self_weight = 1.0 - sum;
    }

    pub(super) fn sends_shared(&self) -> bool {
        self.shared
    }

    pub(super) fn split(&self, slot: usize) -> bool {
        self.split[slot]
    }

    pub(super) fn up(&self, slot: usize) -> bool {
        self.up[slot]
    }

    pub(super) fn edge_targets(&self) -> &[usize] {
        &self.edge_targets
    }

    pub(super) fn view(&self) -> RoundView<'_> {
        RoundView {
            up: &self.up,
            split: &self.split,
            weights: &self.weights,
            self_weight: self.self_weight,
        }
    }
}

#[cfg(test)]
mod method_tests;
#[cfg(test)]
mod tests;
