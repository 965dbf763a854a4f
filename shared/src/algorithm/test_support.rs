//! What the algorithm tests share: the paper's problem with exact
//! gradients, and every experiment's rows.

use crate::config::{Config, Plan};
use crate::engine::{Instance, run_experiment};
use crate::metrics::TraceRow;
use std::ops::ControlFlow;

/// The `wire_float` key of a run with f64 on the wire.
pub(super) const F64: &str = "wire_float = \"f64\"";

/// The paper's problem with exact gradients, seed 1: `top` keys (such as
/// [`F64`]), then `graph`'s, then `rest` (dynamics, experiments).
pub(super) fn exact(top: &str, rounds: u64, graph: &str, rest: &str) -> Instance {
    let c = Config::parse(&format!(
        "rounds = {rounds}\nseed = 1\n{top}\n\n[problem]\nkind = \"logistic-nonconvex\"\n\
         dim = 10\nsamples_per_agent = 200\nnoise_variance = 0.0\n\n[graph]\n{graph}\n\n{rest}"
    ))
    .unwrap();
    Instance::new(Plan::resolve(c).unwrap()).unwrap()
}

/// Every experiment's rows, each as `keep` makes it.
pub(super) fn each_trace<T>(inst: &Instance, keep: impl Fn(&TraceRow) -> T) -> Vec<Vec<T>> {
    (0..inst.plan.experiments.len())
        .map(|e| {
            let mut rows = Vec::new();
            run_experiment(inst, e, &mut |r| {
                rows.push(keep(r));
                ControlFlow::Continue(())
            })
            .unwrap();
            rows
        })
        .collect()
}
