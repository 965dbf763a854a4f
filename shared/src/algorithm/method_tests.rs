//! LEAD, BEER, C-GT and SPARQ-SGD driven directly through a small
//! exchange loop (every agent's gradient, its message if the round
//! communicates, every neighbour's absorb, the step): what they send,
//! what a silent round counts, and that each converges as its paper says.

use super::test_support::{F64, exact};
use crate::engine::{Instance, run_experiment};
use crate::metrics::TraceRow;
use crate::wire::HEADER_LEN;
use std::ops::ControlFlow;

/// The paper problem with exact gradients, f64 on the wire, and
/// `experiments`.
fn instance(rounds: u64, experiments: &str) -> Instance {
    exact(F64, rounds, "kind = \"paper\"", experiments)
}

/// One round's figures of the loop.
#[derive(Debug, Clone, PartialEq)]
struct Round {
    /// `Σ_i ‖x_i − x*‖²` after the round.
    residual: f64,
    /// Nominal bits and wire bytes the round sent (each broadcast once).
    bits: u64,
    wire: u64,
    /// Every agent's iterate after the round.
    x: Vec<Vec<f64>>,
}

/// Runs experiment `index` for the plan's rounds.
fn drive(inst: &Instance, index: usize) -> Vec<Round> {
    let mut agents = inst.agents(index).unwrap();
    let graph = &inst.plan.graph;
    let mut payloads: Vec<Vec<u8>> = agents.iter().map(|a| vec![0; a.payload_len()]).collect();
    let mut out = Vec::new();
    for _ in 0..inst.plan.rounds() {
        let (mut bits, mut wire) = (0, 0);
        let talks: Vec<bool> = agents.iter().map(|a| a.communicates()).collect();
        for (i, a) in agents.iter_mut().enumerate() {
            a.compute_gradient();
            if talks[i] {
                a.encode(&mut payloads[i]).unwrap();
                bits += a.nominal_bits();
                wire += (HEADER_LEN + a.payload_len()) as u64;
            }
        }
        for (i, a) in agents.iter_mut().enumerate() {
            for (slot, &j) in graph.neighbors(i).iter().enumerate() {
                if talks[j] {
                    a.absorb(slot, &payloads[j]).unwrap();
                }
            }
        }
        for a in &mut agents {
            a.finish_round().unwrap();
        }
        let x: Vec<Vec<f64>> = agents.iter().map(|a| a.x().to_vec()).collect();
        let residual = x
            .iter()
            .flat_map(|xi| xi.iter().zip(&inst.optimum.x_star))
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        out.push(Round {
            residual,
            bits,
            wire,
            x,
        });
    }
    out
}

const TOP2: &str = "compressor = { kind = \"top-k\", k = 2 }";

fn lead() -> String {
    format!(
        "[[experiment]]\nname = \"lead\"\nalgorithm = \"lead\"\n{TOP2}\neta = 0.05\ngamma = 1.0\nalpha = 0.05\n"
    )
}
fn beer() -> String {
    format!(
        "[[experiment]]\nname = \"beer\"\nalgorithm = \"beer\"\n{TOP2}\neta = 0.05\ngamma = 0.3\n"
    )
}
fn cgt() -> String {
    format!(
        "[[experiment]]\nname = \"c-gt\"\nalgorithm = \"c-gt\"\n{TOP2}\neta = 0.05\n\
         gamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2\n"
    )
}
fn sparq(sync_every: u64, trigger: &str) -> String {
    format!(
        "[[experiment]]\nname = \"sparq\"\nalgorithm = \"sparq-sgd\"\n{TOP2}\neta = 0.05\n\
         gamma = 0.5\nsync_every = {sync_every}\n{trigger}\n"
    )
}

#[test]
fn lead_sends_nothing_in_round_0_then_one_vector_a_round() {
    let inst = instance(4, &lead());
    let rounds = drive(&inst, 0);
    let a = &inst.agents(0).unwrap()[0];
    assert_eq!(a.sections(), 1);
    assert!(!a.communicates(), "round 0 is a local step");
    assert_eq!((rounds[0].bits, rounds[0].wire), (0, 0));
    let per_message = (HEADER_LEN + a.payload_len()) as u64;
    for r in &rounds[1..] {
        assert_eq!(r.bits, 6 * a.nominal_bits());
        assert_eq!(r.wire, 6 * per_message);
    }
    // round 0 is x − η g(x) exactly, with nothing from any neighbour
    let mut agents = inst.agents(0).unwrap();
    let x0 = agents[0].x().to_vec();
    agents[0].compute_gradient();
    let mut p = vec![0; agents[0].payload_len()];
    assert!(
        matches!(
            agents[0].encode(&mut p),
            Err(super::StepError::Silent { round: 0, .. })
        ),
        "a silent round refuses to encode"
    );
    let g = agents[0].g.clone();
    agents[0].finish_round().unwrap();
    let want: Vec<f64> = x0.iter().zip(&g).map(|(x, g)| x - 0.05 * g).collect();
    assert_eq!(agents[0].x(), &want[..]);
    assert_eq!(rounds[0].x[0], want);
}

#[test]
fn beer_and_c_gt_send_two_sections_every_round() {
    let inst = instance(3, &format!("{}\n{}", beer(), cgt()));
    for index in 0..2 {
        let a = &inst.agents(index).unwrap()[0];
        let codec = inst.plan.experiments[index]
            .compressor
            .build(10, crate::compress::WireFloat::F64)
            .unwrap();
        assert_eq!(a.sections(), 2);
        assert_eq!(a.payload_len(), 2 * codec.payload_len());
        assert_eq!(a.nominal_bits(), 2 * codec.nominal_bits());
        for r in drive(&inst, index) {
            assert_eq!(r.bits, 6 * a.nominal_bits());
        }
    }
}

#[test]
fn a_payload_of_the_wrong_length_is_refused_and_not_used() {
    let inst = instance(2, &beer());
    let mut agents = inst.agents(0).unwrap();
    let len = agents[1].payload_len();
    agents[1].compute_gradient();
    let mut one = vec![0; len / 2];
    assert!(
        agents[1].encode(&mut one).is_err(),
        "a buffer of one section"
    );
    let mut both = vec![0; len];
    agents[1].encode(&mut both).unwrap();
    agents[0].compute_gradient();
    assert!(agents[0].absorb(0, &both[..len / 2]).is_err());
    assert!(agents[0].absorb(0, &both).is_ok());
}

#[test]
fn sparq_sends_only_every_sync_every_rounds() {
    let inst = instance(9, &sparq(3, ""));
    let rounds = drive(&inst, 0);
    for (t, r) in rounds.iter().enumerate() {
        let syncs = (t + 1) % 3 == 0;
        assert_eq!(r.bits > 0, syncs, "round {t}");
        if !syncs {
            assert_eq!(r.wire, 0, "round {t}: a silent round counts nothing");
        }
    }
    assert_eq!(inst.plan.experiments[0].params.algorithm.messages_in(9), 3);
}

#[test]
fn messages_in_counts_the_rounds_that_communicate() {
    let inst = instance(1, &format!("{}\n{}\n{}", lead(), sparq(4, ""), beer()));
    for e in &inst.plan.experiments {
        let a = e.params.algorithm;
        for rounds in [0, 1, 2, 7, 8, 9, 100] {
            let counted = (0..rounds).filter(|&t| a.communicates(t)).count() as u64;
            assert_eq!(a.messages_in(rounds), counted, "{} over {rounds}", e.name);
        }
    }
}

#[test]
fn sparq_with_sync_every_1_and_no_trigger_is_choco_to_the_bit() {
    let choco = format!(
        "[[experiment]]\nname = \"choco\"\nalgorithm = \"choco-sgd\"\n{TOP2}\neta = 0.05\ngamma = 0.5\n"
    );
    let inst = instance(300, &format!("{choco}\n{}", sparq(1, "")));
    let (a, b) = (drive(&inst, 0), drive(&inst, 1));
    assert_eq!(a, b);
    // and through the engine, every convergence column of every row
    let trace = |index| {
        let mut rows: Vec<TraceRow> = Vec::new();
        run_experiment(&inst, index, &mut |r| {
            rows.push(TraceRow { time_s: 0.0, ..*r });
            ControlFlow::Continue(())
        })
        .unwrap();
        rows
    };
    assert_eq!(trace(0), trace(1));
}

#[test]
fn sparq_trigger_skips_small_differences_only_in_sync_rounds() {
    let inst = instance(40, &sparq(2, "trigger = 0.05"));
    let mut agents = inst.agents(0).unwrap();
    let mut skipped = 0;
    for _ in 0..40 {
        let talks = agents[0].communicates();
        for a in &mut agents {
            a.compute_gradient();
        }
        if talks {
            for a in &mut agents {
                if a.suppresses() {
                    skipped += 1;
                } else {
                    let mut p = vec![0; a.payload_len()];
                    a.encode(&mut p).unwrap();
                }
            }
        }
        // no neighbour absorbs here: only the trigger's decisions are checked
        for a in &mut agents {
            a.finish_round().unwrap();
        }
    }
    assert!(skipped > 0, "c_k = 0.05 skips some small differences");
}

/// With exact gradients, Top-2 and the settings: LEAD, BEER and
/// C-GT converge linearly to x* (their papers' claim); SPARQ-SGD, like
/// Choco-SGD, with a constant step, falls far and then stalls.
#[test]
fn each_method_converges_with_top2_and_exact_gradients() {
    let inst = instance(
        1500,
        &format!("{}\n{}\n{}\n{}", lead(), beer(), cgt(), sparq(2, "")),
    );
    let r0: f64 = inst
        .x0
        .iter()
        .flat_map(|x| x.iter().zip(&inst.optimum.x_star))
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    for (index, spec) in inst.plan.experiments.iter().enumerate() {
        let rounds = drive(&inst, index);
        let end = rounds.last().unwrap().residual;
        let linear = spec.name != "sparq";
        let want = if linear { 1e-8 * r0 } else { 1e-1 * r0 };
        assert!(end < want, "{}: r_0 = {r0:e}, r_1500 = {end:e}", spec.name);
        if linear {
            let (a, b) = (rounds[999].residual, rounds[1499].residual);
            assert!(
                b < 0.1 * a,
                "{}: still falling geometrically: {a:e} -> {b:e}",
                spec.name
            );
        }
    }
}

/// Through the in-process engine (its round driver): the same iterates as
/// the loop above, and a ledger that counts nothing in a silent round and
/// both sections of a two-vector message.
#[test]
fn the_engine_runs_each_method_as_the_loop_does() {
    let inst = instance(
        30,
        &format!("{}\n{}\n{}\n{}", lead(), beer(), cgt(), sparq(3, "")),
    );
    for (index, spec) in inst.plan.experiments.iter().enumerate() {
        let ours = drive(&inst, index);
        let mut rows: Vec<TraceRow> = Vec::new();
        run_experiment(&inst, index, &mut |r| {
            rows.push(*r);
            ControlFlow::Continue(())
        })
        .unwrap();
        assert_eq!(rows.len(), 31, "{}", spec.name);
        let (mut bits, mut wire) = (0, 0);
        for (t, (r, row)) in ours.iter().zip(&rows[1..]).enumerate() {
            bits += r.bits;
            wire += r.wire;
            assert_eq!(
                (row.bits, row.wire_bytes),
                (bits, wire),
                "{} round {t}",
                spec.name
            );
            let rel = (row.residual - r.residual).abs() / r.residual;
            assert!(
                rel < 1e-13,
                "{} round {t}: {} vs {}",
                spec.name,
                row.residual,
                r.residual
            );
        }
    }
}
