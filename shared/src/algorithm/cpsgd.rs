//! CP-SGD: the paper's Algorithm 1.
//!
//! `x̂_j = x^c_j + C(x_j − x^c_j)`, `x^c_j ← x^c_j + α_x C(x_j − x^c_j)`,
//! `x ← x − η(γ Σ_j L_ij x̂_j + ω v + g)`, `v ← v + ηω Σ_j L_ij x̂_j`,
//! with `x^c_0 = v_0 = 0`. Each agent keeps its own `x^c_i` and a copy of
//! every neighbour's, updated only from the compressed messages. On a
//! changing graph an edge that misses a round keeps its own `x^c_{i→j}`
//! ([`super::edges`]).

use super::edges::RoundView;
use super::{Rule, all_finite, laplacian_row, primal_dual_update, sub};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct CpSgd {
    v: Vec<f64>,
    xc_own: Vec<f64>,
    xhat_own: Vec<f64>,
    xc: Vec<Vec<f64>>,
    xhat: Vec<Vec<f64>>,
    /// Per slot, once split: `x^c_{i→j}` and `x̂_{i→j}` (empty on a fixed
    /// graph).
    xc_edge: Vec<Vec<f64>>,
    xhat_edge: Vec<Vec<f64>>,
    lap: Vec<f64>,
    eta: Schedule,
    gamma: Schedule,
    omega: Schedule,
    alpha_x: Schedule,
}

impl CpSgd {
    pub(super) fn new(
        d: usize,
        degree: usize,
        changing: bool,
        eta: Schedule,
        gamma: Schedule,
        omega: Schedule,
        alpha_x: Schedule,
    ) -> Self {
        Self {
            v: vec![0.0; d],
            xc_own: vec![0.0; d],
            xhat_own: vec![0.0; d],
            xc: super::vecs(degree, d),
            xhat: super::vecs(degree, d),
            xc_edge: super::vecs(if changing { degree } else { 0 }, d),
            xhat_edge: super::vecs(if changing { degree } else { 0 }, d),
            lap: vec![0.0; d],
            eta,
            gamma,
            omega,
            alpha_x,
        }
    }
}

/// `xhat = xc + q`, `xc += α q`.
#[inline]
fn track(xhat: &mut [f64], xc: &mut [f64], q: &[f64], alpha: f64) {
    for ((h, c), qs) in xhat.iter_mut().zip(xc.iter_mut()).zip(q) {
        *h = *c + qs;
        *c += alpha * qs;
    }
}

impl Rule for CpSgd {
    fn message(&mut self, _t: u64, x: &[f64], _g: &[f64], out: &mut [f64]) {
        sub(out, x, &self.xc_own);
    }

    fn absorb_own(&mut self, t: u64, q: &[f64]) {
        track(&mut self.xhat_own, &mut self.xc_own, q, self.alpha_x.at(t));
    }

    fn absorb(&mut self, t: u64, slot: usize, q: &[f64]) {
        track(
            &mut self.xhat[slot],
            &mut self.xc[slot],
            q,
            self.alpha_x.at(t),
        );
    }

    fn step(&mut self, t: u64, x: &mut [f64], g: &[f64]) -> Option<&'static str> {
        laplacian_row(&mut self.lap, &self.xhat_own, &self.xhat);
        let (eta, gamma, omega) = (self.eta.at(t), self.gamma.at(t), self.omega.at(t));
        primal_dual_update(x, &mut self.v, &self.lap, g, eta, gamma, omega);
        (!all_finite(&self.v)).then_some("the dual variable v")
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.xc_edge[slot].copy_from_slice(&self.xc_own);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, x: &[f64], out: &mut [f64]) {
        sub(out, x, &self.xc_edge[slot]);
    }

    fn absorb_own_edge(&mut self, t: u64, slot: usize, q: &[f64]) {
        track(
            &mut self.xhat_edge[slot],
            &mut self.xc_edge[slot],
            q,
            self.alpha_x.at(t),
        );
    }

    fn step_round(
        &mut self,
        t: u64,
        x: &mut [f64],
        g: &[f64],
        round: &RoundView,
    ) -> Option<&'static str> {
        // edge-wise, antisymmetric over each edge: Σ_i lap_i = 0
        self.lap.fill(0.0);
        for s in round.up_slots() {
            let own = if round.split[s] {
                &self.xhat_edge[s]
            } else {
                &self.xhat_own
            };
            for ((l, o), y) in self.lap.iter_mut().zip(own).zip(&self.xhat[s]) {
                *l += o - y;
            }
        }
        let (eta, gamma, omega) = (self.eta.at(t), self.gamma.at(t), self.omega.at(t));
        primal_dual_update(x, &mut self.v, &self.lap, g, eta, gamma, omega);
        (!all_finite(&self.v)).then_some("the dual variable v")
    }
}
