//! The primal–dual half CP-SGD and PD-SGD share: the dual `v`, the
//! Laplacian term of the iterates' copies, and the update
//! `x ← x − η(γ lap + ω v + g)`, `v ← v + ηω lap`.

use super::edges::{Copies, RoundView};
use super::{Step, all_finite};
use crate::schedule::Schedule;

/// The primal–dual gains.
#[derive(Debug, Clone, Copy)]
pub(super) struct Gains {
    pub(super) eta: Schedule,
    pub(super) gamma: Schedule,
    pub(super) omega: Schedule,
}

/// The dual `v` and the Laplacian term's buffer.
#[derive(Debug)]
pub(super) struct PrimalDual {
    v: Vec<f64>,
    lap: Vec<f64>,
    p: Gains,
}

impl PrimalDual {
    pub(super) fn new(d: usize, p: Gains) -> Self {
        Self {
            v: vec![0.0; d],
            lap: vec![0.0; d],
            p,
        }
    }

    /// `x_t → x_{t+1}` from the Laplacian term of `copies` (`round`'s on a
    /// changing graph); names `v` if it is not finite.
    pub(super) fn update(&mut self, s: Step<'_>, copies: &Copies) -> Option<&'static str> {
        let Step { t, x, g, round } = s;
        match round {
            None => laplacian_row(&mut self.lap, copies),
            Some(r) => edge_laplacian(&mut self.lap, copies, r),
        }
        let (eta, gamma, omega) = (self.p.eta.at(t), self.p.gamma.at(t), self.p.omega.at(t));
        let eo = eta * omega;
        for (((xs, vs), l), gs) in x.iter_mut().zip(self.v.iter_mut()).zip(&self.lap).zip(g) {
            *xs -= eta * (gamma * l + omega * *vs + gs);
            *vs += eo * l;
        }
        (!all_finite(&self.v)).then_some("the dual variable v")
    }
}

/// `lap = deg · own − Σ_slots nb[slot]`, slots in order: `Σ_j L_ij y_j`.
fn laplacian_row(lap: &mut [f64], copies: &Copies) {
    let deg = copies.nb.len() as f64;
    for (l, o) in lap.iter_mut().zip(copies.own.shared()) {
        *l = deg * o;
    }
    for y in &copies.nb {
        for (l, v) in lap.iter_mut().zip(y) {
            *l -= v;
        }
    }
}

/// `lap = Σ_{s up} (own_s − nb[s])`: edge-wise, antisymmetric over each
/// edge, so `Σ_i lap_i = 0` (none up: no consensus term).
fn edge_laplacian(lap: &mut [f64], copies: &Copies, round: &RoundView) {
    lap.fill(0.0);
    for s in round.up_slots() {
        let own = copies.own.on(round, s);
        for ((l, o), y) in lap.iter_mut().zip(own).zip(&copies.nb[s]) {
            *l += o - y;
        }
    }
}
