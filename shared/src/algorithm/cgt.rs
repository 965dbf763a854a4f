//! C-GT, compressed gradient tracking (Liao, Li, Huang, Pu 2021,
//! Algorithm 1), with the tracker `y_0 = g(x_0)`, the last gradient
//! `g_0 = g(x_0)` and the references `h^x_0 = h^y_0 = 0`. Each round:
//!
//! `q^x = C(x − h^x_i)`, `q^y = C(y − h^y_i)` travel in one message of two
//! sections; `x̂_j = h^x_j + q^x_j`, `ŷ_j = h^y_j + q^y_j`,
//! `h^x_j ← h^x_j + α_x q^x_j`, `h^y_j ← h^y_j + α_y q^y_j` for
//! `j ∈ N_i ∪ {i}`; `x' = x − γ_x Σ_j w_ij (x̂_i − x̂_j) − η y`;
//! `g' = g(x')`; `y ← y − γ_y Σ_j w_ij (ŷ_i − ŷ_j) + g' − g`; `x ← x'`.
//!
//! Phases: the message is sent at the start of the round, so round `t`'s
//! step makes `x'` and the `y` update, which needs `g(x')`, runs at the
//! start of round `t + 1`, in [`Rule::gradient_taken`], from the `ŷ`
//! copies of round `t` (still held) and round `t`'s `γ_y`. Round 0's
//! gradient is the one at `x_0`: it starts `y` and `g`. The oracle is
//! therefore called at `x_0, …, x_{T−1}`, as the algorithm calls it; the
//! last `y` update, which no iterate depends on, is not made. The mixing
//! row of that update is taken in round `t`'s step (the `ŷ` copies do not
//! move before round `t + 1`'s gradient), so it is round `t`'s, with round
//! `t`'s weights on a changing graph.
//!
//! On a changing graph `h^x` and `h^y` are kept per edge
//! ([`super::edges`]): an edge that misses a round keeps its own
//! references at both ends, and both mixing rows run over the round's
//! edges, each edge's term antisymmetric, so the mean of `y` stays the
//! mean of the gradients.

use super::edges::{Mixing, RoundView, Shape, Side, Tracked, Whose};
use super::tracking::Tracker;
use super::{Rule, Step, all_finite};
use crate::schedule::Schedule;

/// C-GT's parameters.
#[derive(Debug, Clone, Copy)]
pub(super) struct Gains {
    pub(super) eta: Schedule,
    pub(super) gamma_x: Schedule,
    pub(super) gamma_y: Schedule,
    pub(super) alpha_x: Schedule,
    pub(super) alpha_y: Schedule,
}

#[derive(Debug)]
pub(super) struct CGt {
    /// The tracker `y`.
    tracker: Tracker,
    /// `h^x` and `x̂`.
    hx: Tracked,
    /// `h^y` and `ŷ`.
    hy: Tracked,
    mix: Vec<f64>,
    /// The last round's mixing row of `ŷ`, for its `y` update.
    mix_y: Vec<f64>,
    w: Vec<f64>,
    p: Gains,
}

impl CGt {
    pub(super) fn new(at: Shape, w: Vec<f64>, p: Gains) -> Self {
        Self {
            tracker: Tracker::new(at.d),
            hx: Tracked::new(at),
            hy: Tracked::new(at),
            mix: vec![0.0; at.d],
            mix_y: vec![0.0; at.d],
            w,
            p,
        }
    }

    /// The message on `side`: `x − h^x`, then `y − h^y`.
    fn message_on(&self, side: Side, x: &[f64], out: &mut [f64]) {
        let (to_x, to_y) = out.split_at_mut(x.len());
        super::sub(to_x, x, self.hx.h.own.get(side));
        super::sub(to_y, &self.tracker.v, self.hy.h.own.get(side));
    }
}

impl Rule for CGt {
    fn gradient_taken(&mut self, t: u64, g: &[f64], _round: Option<&RoundView>) {
        match t {
            0 => self.tracker.start(g),
            // round t − 1's y update: y − γ_y (I − W) ŷ = y + γ_y mix
            _ => self
                .tracker
                .update(&self.mix_y, self.p.gamma_y.at(t - 1), g),
        }
    }

    fn message(&mut self, _t: u64, x: &[f64], _g: &[f64], out: &mut [f64]) {
        self.message_on(Side::Shared, x, out);
    }

    fn absorb(&mut self, t: u64, whose: Whose, q: &[f64]) {
        let (qx, qy) = q.split_at(q.len() / 2);
        self.hx.absorb(whose, qx, self.p.alpha_x.at(t));
        self.hy.absorb(whose, qy, self.p.alpha_y.at(t));
    }

    fn step(&mut self, s: Step<'_>) -> Option<&'static str> {
        let Step { t, x, round, .. } = s;
        // x − γ_x (I − W) x̂ − η y = x + γ_x mix − η y
        let by = Mixing::of(&self.w, round);
        self.hx.hat.mixing_row(&mut self.mix, by);
        self.hy.hat.mixing_row(&mut self.mix_y, by);
        let (gamma, eta) = (self.p.gamma_x.at(t), self.p.eta.at(t));
        self.tracker.descend(x, &self.mix, gamma, eta);
        (!all_finite(&self.tracker.v)).then_some("the tracker y")
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.hx.split(slot);
        self.hy.split(slot);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, x: &[f64], out: &mut [f64]) {
        self.message_on(Side::Edge(slot), x, out);
    }
}
