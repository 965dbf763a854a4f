//! LEAD (Liu, Li, Wang, Tang, Yan, ICLR 2021, Algorithm 1), with the dual
//! `D_0 = 0` and the reference `H_0 = 0`:
//!
//! - round 0: `x ← x − η g`, no message;
//! - round `t ≥ 1`: `y = x − η g − η d`; `q = C(y − h_i)` is broadcast;
//!   `ŷ_j = h_j + q_j`, `h_j ← h_j + α q_j` for `j ∈ N_i ∪ {i}`;
//!   `d ← d + γ/(2η) Σ_j w_ij (ŷ_i − ŷ_j)`; `x ← x − η g − η d`, with the
//!   new `d` and the same `g`.
//!
//! Round 0 is the agent's round without messages
//! ([`super::Algorithm::communicates`]). Phases of the others: the
//! gradient at `x_t`; the message `y − h_i`; absorbing is the
//! `COMM` step (`ŷ`, `h`); the step updates `d`, then `x`. The paper's
//! `H_w = W H` is not kept: every agent holds its neighbours' `h_j` and
//! `ŷ_j`, so `Ŷ − Ŷ_w` is the mixing row itself.
//!
//! On a changing graph `h` is kept per edge ([`super::edges`]): an edge
//! that misses a round keeps its own `h_{i→j}` at both ends, its messages
//! are then `C(y − h_{i→j})`, and the dual update runs over the round's
//! edges with the round's weights, edge-wise antisymmetric, so `Σ_i d_i`
//! stays zero, as the fixed point `x*` needs.

use super::edges::{Mixing, Shape, Side, Tracked, Whose};
use super::{Rule, Step, all_finite};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct Lead {
    dual: Vec<f64>,
    /// This round's `y = x − η g − η d`, which every message is taken from.
    y: Vec<f64>,
    /// `h` and `ŷ`.
    tracked: Tracked,
    mix: Vec<f64>,
    w: Vec<f64>,
    eta: Schedule,
    gamma: Schedule,
    alpha: Schedule,
}

impl Lead {
    pub(super) fn new(
        at: Shape,
        w: Vec<f64>,
        eta: Schedule,
        gamma: Schedule,
        alpha: Schedule,
    ) -> Self {
        Self {
            dual: vec![0.0; at.d],
            y: vec![0.0; at.d],
            tracked: Tracked::new(at),
            mix: vec![0.0; at.d],
            w,
            eta,
            gamma,
            alpha,
        }
    }
}

impl Rule for Lead {
    fn message(&mut self, t: u64, x: &[f64], g: &[f64], out: &mut [f64]) {
        let eta = self.eta.at(t);
        for (((ys, xs), gs), ds) in self.y.iter_mut().zip(x).zip(g).zip(&self.dual) {
            *ys = xs - eta * gs - eta * ds;
        }
        super::sub(out, &self.y, self.tracked.h.own.shared());
    }

    fn absorb(&mut self, t: u64, whose: Whose, q: &[f64]) {
        self.tracked.absorb(whose, q, self.alpha.at(t));
    }

    fn step(&mut self, s: Step<'_>) -> Option<&'static str> {
        let Step { t, x, g, round } = s;
        let eta = self.eta.at(t);
        // d + γ/(2η) (I − W) ŷ = d − γ/(2η) mix
        let by = Mixing::of(&self.w, round);
        self.tracked.hat.mixing_row(&mut self.mix, by);
        let c = self.gamma.at(t) / (2.0 * eta);
        for (ds, m) in self.dual.iter_mut().zip(&self.mix) {
            *ds -= c * m;
        }
        for ((xs, gs), ds) in x.iter_mut().zip(g).zip(&self.dual) {
            *xs = *xs - eta * gs - eta * ds;
        }
        (!all_finite(&self.dual)).then_some("the dual variable d")
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.tracked.split(slot);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, _x: &[f64], out: &mut [f64]) {
        super::sub(out, &self.y, self.tracked.h.own.get(Side::Edge(slot)));
    }
}
