//! The rules that send their iterate as it is (DSGD, PD-SGD): both ends
//! hold the decoded iterates, and only the step tells the rules apart.

use super::edges::{Copies, Shape, Whose};
use super::{Rule, Step};

/// The step of a rule that sends its iterate.
pub(super) trait IterateStep: Send + std::fmt::Debug {
    /// [`Rule::step`], from the decoded iterates `x` (its own and its
    /// neighbours').
    fn step(&mut self, s: Step<'_>, x: &Copies) -> Option<&'static str>;
}

/// The [`Rule`] of an [`IterateStep`].
#[derive(Debug)]
pub(super) struct SendsIterate<S> {
    x: Copies,
    step: S,
}

impl<S: IterateStep> SendsIterate<S> {
    /// Its copies have no per-edge ones: it sends the iterate itself,
    /// which no missed round can leave stale.
    pub(super) fn new(at: Shape, step: S) -> Self {
        Self {
            x: Copies::new(Shape {
                changing: false,
                ..at
            }),
            step,
        }
    }
}

impl<S: IterateStep> Rule for SendsIterate<S> {
    fn message(&mut self, _t: u64, x: &[f64], _g: &[f64], out: &mut [f64]) {
        out.copy_from_slice(x);
    }

    fn absorb(&mut self, _t: u64, whose: Whose, q: &[f64]) {
        self.x.get_mut(whose).copy_from_slice(q);
    }

    fn step(&mut self, s: Step<'_>) -> Option<&'static str> {
        self.step.step(s, &self.x)
    }
}
