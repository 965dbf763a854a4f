//! DSGD: `x_i ← Σ_j w_ij x_j − η g_i` with Metropolis–Hastings weights
//! `w_ij = 1 / (1 + max(d_i, d_j))`, `w_ii = 1 − Σ_j w_ij`. Neighbours'
//! iterates arrive through the experiment's compressor (identity by default).

use super::Step;
use super::edges::Copies;
use super::iterate::IterateStep;
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct Dsgd {
    w: Vec<f64>,
    w_self: f64,
    eta: Schedule,
}

impl Dsgd {
    pub(super) fn new(w: Vec<f64>, w_self: f64, eta: Schedule) -> Self {
        Self { w, w_self, eta }
    }
}

/// `x = w_self own + Σ_slots w y_slot` over the decoded iterates `y`, for
/// the `(slot, w)` that `weights` yields.
fn mix(x: &mut [f64], y: &Copies, w_self: f64, weights: impl Iterator<Item = (usize, f64)>) {
    for (xs, o) in x.iter_mut().zip(y.own.shared()) {
        *xs = w_self * o;
    }
    for (s, w) in weights {
        for (xs, v) in x.iter_mut().zip(&y.nb[s]) {
            *xs += w * v;
        }
    }
}

impl IterateStep for Dsgd {
    fn step(&mut self, s: Step<'_>, y: &Copies) -> Option<&'static str> {
        let Step { t, x, g, round } = s;
        match round {
            None => mix(x, y, self.w_self, self.w.iter().copied().enumerate()),
            // an agent without an edge this round sent nothing and takes a
            // plain local step
            Some(r) if r.up_slots().next().is_some() => {
                mix(x, y, r.self_weight, r.up_slots().map(|s| (s, r.weights[s])));
            }
            Some(_) => {}
        }
        let eta = self.eta.at(t);
        for (xs, gs) in x.iter_mut().zip(g) {
            *xs -= eta * gs;
        }
        None
    }
}
