//! The in-process engine on the paper config: one experiment of 2000
//! rounds per iteration, and the whole config (six experiments); and the
//! start-up before the first round, the data and the search for x*.

use criterion::{Criterion, criterion_group, criterion_main};
use shared::config::{Config, Plan};
use shared::engine::{Instance, run_experiment};
use std::hint::black_box;
use std::ops::ControlFlow;

fn paper_instance() -> Instance {
    Instance::new(Plan::resolve(Config::paper()).expect("paper config")).expect("optimum")
}

fn engine(c: &mut Criterion) {
    let inst = paper_instance();
    let mut g = c.benchmark_group("engine/paper");
    g.sample_size(10);
    for (i, e) in inst.plan.experiments.iter().enumerate() {
        g.bench_function(&e.name, |b| {
            b.iter(|| {
                let mut last = 0.0;
                run_experiment(&inst, i, &mut |row| {
                    last = row.min_residual;
                    ControlFlow::Continue(())
                })
                .expect("runs");
                black_box(last)
            })
        });
    }
    g.bench_function("all-experiments-sequential", |b| {
        b.iter(|| {
            for i in 0..inst.plan.experiments.len() {
                run_experiment(&inst, i, &mut |_| ControlFlow::Continue(())).expect("runs");
            }
        })
    });
    g.finish();
}

/// `Instance::new`: the synthetic data and the optimum search, with the
/// default starts and with one descent.
fn startup(c: &mut Criterion) {
    let plan = Plan::resolve(Config::paper()).expect("paper config");
    let mut single = plan.clone();
    single.problem.optimum.starts = Some(1);
    let mut g = c.benchmark_group("startup/paper");
    g.sample_size(20);
    for (name, plan) in [("default-starts", plan), ("one-start", single)] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(Instance::new(plan.clone()).expect("optimum").optimum.f_star))
        });
    }
    g.finish();
}

criterion_group!(benches, engine, startup);
criterion_main!(benches);
