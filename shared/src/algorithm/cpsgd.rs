//! CP-SGD: the paper's Algorithm 1.
//!
//! `x̂_j = x^c_j + C(x_j − x^c_j)`, `x^c_j ← x^c_j + α_x C(x_j − x^c_j)`,
//! `x ← x − η(γ Σ_j L_ij x̂_j + ω v + g)`, `v ← v + ηω Σ_j L_ij x̂_j`,
//! with `x^c_0 = v_0 = 0`. Each agent keeps its own `x^c_i` and a copy of
//! every neighbour's, updated only from the compressed messages. On a
//! changing graph an edge that misses a round keeps its own `x^c_{i→j}`
//! ([`super::edges`]).

use super::edges::{Shape, Side, Tracked, Whose};
use super::primal_dual::{Gains, PrimalDual};
use super::{Rule, Step, sub};
use crate::schedule::Schedule;

#[derive(Debug)]
pub(super) struct CpSgd {
    /// `x^c` and `x̂`.
    xc: Tracked,
    pd: PrimalDual,
    alpha_x: Schedule,
}

impl CpSgd {
    pub(super) fn new(at: Shape, p: Gains, alpha_x: Schedule) -> Self {
        Self {
            xc: Tracked::new(at),
            pd: PrimalDual::new(at.d, p),
            alpha_x,
        }
    }
}

impl Rule for CpSgd {
    fn message(&mut self, _t: u64, x: &[f64], _g: &[f64], out: &mut [f64]) {
        sub(out, x, self.xc.h.own.shared());
    }

    fn absorb(&mut self, t: u64, whose: Whose, q: &[f64]) {
        self.xc.absorb(whose, q, self.alpha_x.at(t));
    }

    fn step(&mut self, s: Step<'_>) -> Option<&'static str> {
        self.pd.update(s, &self.xc.hat)
    }

    fn per_edge(&self) -> bool {
        true
    }

    fn split(&mut self, slot: usize) {
        self.xc.split(slot);
    }

    fn edge_message(&mut self, _t: u64, slot: usize, x: &[f64], out: &mut [f64]) {
        sub(out, x, self.xc.h.own.get(Side::Edge(slot)));
    }
}
