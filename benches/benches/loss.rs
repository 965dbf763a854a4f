//! The local objective's kernels on one agent's data: the gradient alone
//! (what the oracle computes every round), value and gradient in one pass
//! (what the metrics compute at x̄), and a Hessian-vector product (the
//! optimum search); the paper's m = 200 samples at d = 10 and d = 1000.
//! Throughput in samples.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use shared::config::{Config, Plan};
use std::hint::black_box;

fn loss(c: &mut Criterion) {
    for dim in [10u64, 1000] {
        let mut config = Config::paper();
        config.problem.dim = Some(dim);
        let plan = Plan::resolve(config).expect("valid");
        let p = plan.local_problem(0);
        let x = plan.initial_point(0);
        let d = x.len();
        let mut g = c.benchmark_group(format!("loss/d={dim}"));
        g.throughput(Throughput::Elements(p.samples() as u64));
        let mut grad = vec![0.0; d];
        g.bench_function("gradient", |b| {
            b.iter(|| p.gradient(black_box(&x), &mut grad))
        });
        g.bench_function("value_and_gradient", |b| {
            b.iter(|| p.value_and_gradient(black_box(&x), &mut grad))
        });
        let dir: Vec<f64> = (0..d).map(|s| (s as f64).sin()).collect();
        let mut out = vec![0.0; d];
        g.bench_function("hessian_vector", |b| {
            b.iter(|| p.hessian_vector(black_box(&x), &dir, &mut out))
        });
        g.finish();
    }
}

criterion_group!(benches, loss);
criterion_main!(benches);
