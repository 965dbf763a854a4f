//! BEER (Zhao, Li, Li, Richtárik, Chi, NeurIPS 2022, Algorithm 1), with
//! the tracker `v_0 = g(x_0)`, the last gradient `g_0 = g(x_0)` and the
//! references `h_0 = s_0 = 0`. Each round:
//!
//! `x ← x + γ Σ_j w_ij (h_j − h_i) − η v`; `h ← h + C(x − h)`;
//! `g' = g(x)`; `v ← v + γ Σ_j w_ij (s_j − s_i) + g' − g`;
//! `s ← s + C(v − s)`; `g ← g'`.
//!
//! Both compressed vectors travel in one message of two sections
//! (`x − h_i`, then `v − s_i`), sent at the end of the round's
//! computation; every agent applies its neighbours' before the next
//! round. Phases: [`Rule::before_gradient`] moves `x` (it needs only the
//! previous round's copies), the gradient is taken at the new `x`,
//! [`Rule::gradient_taken`] updates `v`; the message is the two
//! differences; absorbing adds them to the copies; the step has nothing
//! left to do. The gradient at `x_0` is taken once before round 0.
//!
//! On a changing graph `h` and `s` are kept per edge ([`super::edges`]):
//! round `t` mixes the copies it holds (last updated in the last round its
//! edge was up) with round `t`'s weights, over round `t`'s edges, the ones
//! its message then travels on. Each edge's term is antisymmetric, so the
//! mean of `v` stays the mean of the gradients, which tracking needs.

use super::edges::{Copies, Mixing, RoundView, Shape, Side, Whose};
use super::tracking::Tracker;
use super::{Rule, Step, all_finite};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct Beer {
    tracker: Tracker,
    h: Copies,
    s: Copies,
    mix: Vec<f64>,
    w: Vec<f64>,
    eta: Schedule,
    gamma: Schedule,
}

impl Beer {
    pub(super) fn new(at: Shape, w: Vec<f64>, eta: Schedule, gamma: Schedule) -> Self {
        Self {
            tracker: Tracker::new(at.d),
            h: Copies::new(at),
            s: Copies::new(at),
            mix: vec![0.0; at.d],
            w,
            eta,
            gamma,
        }
    }

    /// The message on `side`: `x − h`, then `v − s`.
    fn message_on(&self, side: Side, x: &[f64], out: &mut [f64]) {
        let (to_h, to_s) = out.split_at_mut(x.len());
        super::sub(to_h, x, self.h.own.get(side));
        super::sub(to_s, &self.tracker.v, self.s.own.get(side));
    }
}

impl Rule for Beer {
    fn needs_initial_gradient(&self) -> bool {
        true
    }

    fn initial_gradient(&mut self, g: &[f64]) {
        self.tracker.start(g);
    }

    fn before_gradient(&mut self, t: u64, x: &mut [f64], round: Option<&RoundView>) {
        let by = Mixing::of(&self.w, round);
        self.h.mixing_row(&mut self.mix, by);
        let (gamma, eta) = (self.gamma.at(t), self.eta.at(t));
        self.tracker.descend(x, &self.mix, gamma, eta);
    }

    fn gradient_taken(&mut self, t: u64, g: &[f64], round: Option<&RoundView>) {
        let by = Mixing::of(&self.w, round);
        self.s.mixing_row(&mut self.mix, by);
        self.tracker.update(&self.mix, self.gamma.at(t), g);
    }

    fn message(&mut self, _t: u64, x: &[f64], _g: &[f64], out: &mut [f64]) {
        self.message_on(Side::Shared, x, out);
    }

    fn absorb(&mut self, _t: u64, whose: Whose, q: &[f64]) {
        let (qh, qs) = q.split_at(q.len() / 2);
        self.h.add(whose, qh);
        self.s.add(whose, qs);
    }

    fn step(&mut self, _: Step<'_>) -> Option<&'static str> {
        (!all_finite(&self.tracker.v)).then_some("the tracker v")
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.h.split(slot);
        self.s.split(slot);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, x: &[f64], out: &mut [f64]) {
        self.message_on(Side::Edge(slot), x, out);
    }
}
