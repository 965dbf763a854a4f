//! Primal–dual SGD without compression (Yi et al.), eqs.
//! (iterationxp)–(iterationv): every agent sends `x` itself, and the step
//! is CP-SGD's ([`super::primal_dual`]) over the iterates.

use super::Step;
use super::edges::Copies;
use super::iterate::IterateStep;
use super::primal_dual::PrimalDual;

impl IterateStep for PrimalDual {
    fn step(&mut self, s: Step<'_>, x: &Copies) -> Option<&'static str> {
        self.update(s, x)
    }
}
