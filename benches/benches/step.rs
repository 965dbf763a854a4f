//! One round of one agent for each algorithm: gradient, encode, absorb the
//! neighbours' messages, step; on the paper problem (d = 10) and a wider
//! one (d = 1000).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use shared::algorithm::{Agent, AgentSetup, AlgorithmKind};
use shared::compress::CompressorSpec;
use shared::config::{Config, Plan};
use std::hint::black_box;

fn plan(dim: u64) -> Plan {
    let mut c = Config::paper();
    c.problem.dim = Some(dim);
    let k = (dim / 5).max(1);
    for e in &mut c.experiments {
        if let Some(CompressorSpec::TopK { k: top }) = &mut e.compressor {
            *top = k;
        }
    }
    let mut pd = c.experiments[2].clone();
    pd.name = "PD-SGD".into();
    pd.algorithm = AlgorithmKind::PdSgd;
    pd.compressor = None;
    pd.alpha_x = None;
    c.experiments.push(pd);
    Plan::resolve(c).expect("valid")
}

fn steps(c: &mut Criterion) {
    for dim in [10u64, 1000] {
        let plan = plan(dim);
        let mut g = c.benchmark_group(format!("step/d={dim}"));
        let local = plan.local_problem(0);
        let x0 = plan.initial_point(0);
        for spec in &plan.experiments {
            let mk = || {
                Agent::new(AgentSetup {
                    id: 0,
                    graph: &plan.graph,
                    spec,
                    local: local.clone(),
                    x0: &x0,
                    oracle: plan.problem.oracle,
                    seed: 1,
                    wire: plan.config.wire_float,
                })
                .expect("agent")
            };
            let mut agent = mk();
            let mut out = vec![0u8; agent.payload_len()];
            // a neighbour's message: agent 0's own, for a realistic payload
            agent.compute_gradient();
            agent.encode(&mut out).expect("encode");
            let msg = out.clone();
            let deg = plan.graph.degree(0);
            let mut agent = mk();
            g.bench_function(BenchmarkId::new(spec.kind.name(), &spec.name), |b| {
                b.iter(|| {
                    agent.compute_gradient();
                    agent.encode(&mut out).expect("encode");
                    for slot in 0..deg {
                        agent.absorb(slot, black_box(&msg)).expect("absorb");
                    }
                    agent.finish_round().expect("step");
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, steps);
criterion_main!(benches);
