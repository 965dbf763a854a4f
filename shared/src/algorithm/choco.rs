//! Choco-SGD (Koloskova, Stich, Jaggi 2019, Algorithm 2), `x̂_0 = 0`:
//! `x^{+½} = x − η g`; `q_i = C(x^{+½} − x̂_i)`; `x̂_j ← x̂_j + q_j` for
//! `j ∈ N_i ∪ {i}`; `x ← x^{+½} + γ Σ_j w_ij (x̂_j − x̂_i)`. On a changing
//! graph an edge that misses a round keeps its own `x̂_{i→j}`
//! ([`super::edges`]).
//!
//! SPARQ-SGD (Singh, Data, George, Diggavi 2019, Algorithm 1) is this rule
//! in the rounds `t` with `t + 1` a multiple of `H = sync_every`; every
//! other round is the agent's local step `x ← x − η g` alone, with no
//! message ([`super::Algorithm::communicates`]), which no edge can miss.
//! Its event trigger (send only when `‖x^{+½} − x̂_i‖² > c_t η_t²`) is the
//! agent's trigger with `c_k = c_t η_t²`. With `H = 1` it is Choco-SGD to
//! the bit.

use super::edges::{Copies, Shape, Side, Whose};
use super::{Rule, Step};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct Choco {
    xhat: Copies,
    x_half: Vec<f64>,
    w: Vec<f64>,
    eta: Schedule,
    gamma: Schedule,
}

impl Choco {
    pub(super) fn new(at: Shape, w: Vec<f64>, eta: Schedule, gamma: Schedule) -> Self {
        Self {
            xhat: Copies::new(at),
            x_half: vec![0.0; at.d],
            w,
            eta,
            gamma,
        }
    }

    /// `x += γ w (x̂_j − own)`.
    fn mix_in(x: &mut [f64], c: f64, y: &[f64], own: &[f64]) {
        for ((xs, v), o) in x.iter_mut().zip(y).zip(own) {
            *xs += c * (v - o);
        }
    }
}

impl Rule for Choco {
    fn message(&mut self, t: u64, x: &[f64], g: &[f64], out: &mut [f64]) {
        let eta = self.eta.at(t);
        for ((h, xs), gs) in self.x_half.iter_mut().zip(x).zip(g) {
            *h = xs - eta * gs;
        }
        super::sub(out, &self.x_half, self.xhat.own.shared());
    }

    fn absorb(&mut self, _t: u64, whose: Whose, q: &[f64]) {
        self.xhat.add(whose, q);
    }

    fn step(&mut self, s: Step<'_>) -> Option<&'static str> {
        let Step { t, x, round, .. } = s;
        let gamma = self.gamma.at(t);
        x.copy_from_slice(&self.x_half);
        match round {
            None => {
                for (y, w) in self.xhat.nb.iter().zip(&self.w) {
                    Self::mix_in(x, gamma * w, y, self.xhat.own.shared());
                }
            }
            Some(r) => {
                for s in r.up_slots() {
                    let c = gamma * r.weights[s];
                    Self::mix_in(x, c, &self.xhat.nb[s], self.xhat.own.on(r, s));
                }
            }
        }
        None
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.xhat.split(slot);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, _x: &[f64], out: &mut [f64]) {
        super::sub(out, &self.x_half, self.xhat.own.get(Side::Edge(slot)));
    }
}
