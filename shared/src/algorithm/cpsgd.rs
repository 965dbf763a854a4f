//! CP-SGD: the paper's Algorithm 1.
//!
//! `x̂_j = x^c_j + C(x_j − x^c_j)`, `x^c_j ← x^c_j + α_x C(x_j − x^c_j)`,
//! `x ← x − η(γ Σ_j L_ij x̂_j + ω v + g)`, `v ← v + ηω Σ_j L_ij x̂_j`,
//! with `x^c_0 = v_0 = 0`. Each agent keeps its own `x^c_i` and a copy of
//! every neighbour's, updated only from the compressed messages.

use super::{Rule, all_finite, laplacian_row, primal_dual_update, sub};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct CpSgd {
    v: Vec<f64>,
    xc_own: Vec<f64>,
    xhat_own: Vec<f64>,
    xc: Vec<Vec<f64>>,
    xhat: Vec<Vec<f64>>,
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
}
