//! The per-edge copies of LEAD, BEER, C-GT and SPARQ-SGD (and CP-SGD's and
//! Choco-SGD's, which they share): on a graph that does not change the
//! per-edge path is the shared one to the bit, a round without messages
//! misses nothing, an edge that misses a round keeps its own copy at both
//! ends, and the methods that reach `x*` still do through outages.

use crate::algorithm::test_support::{F64, each_trace, exact};
use crate::dynamics::RoundGraph;
use crate::engine::Instance;

const TOP2: &str = "compressor = { kind = \"top-k\", k = 2 }";

/// Every method with references, with the settings of
/// `algorithm/method_tests.rs` (`name`, then its keys).
fn methods() -> Vec<(&'static str, String)> {
    vec![
        (
            "cp",
            "algorithm = \"cp-sgd\"\ngamma = 4.0\nomega = 0.5\nalpha_x = 0.2".into(),
        ),
        ("choco", "algorithm = \"choco-sgd\"\ngamma = 0.2".into()),
        (
            "lead",
            "algorithm = \"lead\"\ngamma = 1.0\nalpha = 0.05".into(),
        ),
        ("beer", "algorithm = \"beer\"\ngamma = 0.3".into()),
        (
            "c-gt",
            "algorithm = \"c-gt\"\ngamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2"
                .into(),
        ),
        (
            "sparq",
            "algorithm = \"sparq-sgd\"\ngamma = 0.5\nsync_every = 3".into(),
        ),
    ]
}

fn experiments(names: &[&str], compressor: &str) -> String {
    methods()
        .into_iter()
        .filter(|(n, _)| names.contains(n))
        .map(|(n, keys)| {
            format!("[[experiment]]\nname = \"{n}\"\n{keys}\n{compressor}\neta = 0.05\n")
        })
        .collect()
}

/// Exact gradients on the paper's problem, f64 on the wire; `graph` and
/// `extra` keys.
fn instance(rounds: u64, graph: &str, extra: &str, experiments: &str) -> Instance {
    exact(F64, rounds, graph, &format!("{extra}\n{experiments}"))
}

/// Every experiment's residual (as bits) and nominal bits sent, after
/// each round.
fn residuals(inst: &Instance) -> Vec<Vec<(u64, u64)>> {
    each_trace(inst, |r| (r.residual.to_bits(), r.bits))
}

/// CP-SGD is left out: on a changing graph its Laplacian is written
/// edge-wise, `Σ_j (x̂_i − x̂_j)`, for an exact zero dual sum, which
/// rounds otherwise than the fixed graph's `d_i x̂_i − Σ_j x̂_j`.
const BITWISE: [&str; 5] = ["choco", "lead", "beer", "c-gt", "sparq"];

#[test]
fn on_a_graph_that_does_not_change_the_per_edge_path_is_the_shared_one() {
    // an outage after the last round makes the graph "change": every
    // agent takes the per-edge path, whose weights and copies are then the
    // fixed graph's
    let exps = experiments(&BITWISE, TOP2);
    let late = "[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [1000, 1001]\n";
    let fixed = instance(60, "kind = \"paper\"", "", &exps);
    let edges = instance(60, "kind = \"paper\"", late, &exps);
    assert!(fixed.plan.changing_graph().is_none());
    assert!(edges.plan.changing_graph().is_some());
    let (a, b) = (residuals(&fixed), residuals(&edges));
    for (name, (a, b)) in BITWISE.iter().zip(a.iter().zip(&b)) {
        assert_eq!(a.len(), 61, "{name}");
        assert!(a == b, "{name}: the per-edge path differs");
    }
}

#[test]
fn a_round_without_messages_misses_nothing() {
    // LEAD's round 0 and SPARQ-SGD's rounds 0 and 1 (sync_every = 3) send
    // nothing: an edge down in them splits nothing, to the bit
    let down = |between: &str, rounds: &str| {
        format!("[[dynamics.link_down]]\nbetween = {between}\nrounds = {rounds}\n")
    };
    for (name, quiet, loud) in [
        ("lead", down("[0, 1]", "[0, 1]"), down("[0, 1]", "[0, 2]")),
        ("sparq", down("[2, 3]", "[0, 2]"), down("[2, 3]", "[0, 3]")),
    ] {
        let exps = experiments(&[name], TOP2);
        let run = |extra: &str| residuals(&instance(40, "kind = \"paper\"", extra, &exps));
        let (none, quiet, loud) = (run(""), run(&quiet), run(&loud));
        assert_eq!(none, quiet, "{name}");
        // the same edge down in a round that talks does change the run
        assert!(none != loud, "{name}");
    }
}

/// BEER on a ring of 4 with the identity codec, edge 1-2 down in rounds
/// [3, 5): after the outage, agent 1's message to 2 is `x_1 − h_{1→2}`
/// against the copy agent 2 holds (the sum of what 2 took from 1), not
/// against agent 1's shared `h_1`, which moved on with agent 0.
#[test]
fn an_edge_that_misses_a_round_keeps_its_copy_at_both_ends() {
    let exps = experiments(&["beer"], "compressor = { kind = \"identity\" }");
    let outage = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [3, 5]\n";
    let inst = instance(8, "kind = \"ring\"\nagents = 4", outage, &exps);
    let (graph, dynamics) = (&inst.plan.graph, inst.plan.changing_graph().unwrap());
    let mut agents = inst.agents(0).unwrap();
    let d = agents[0].x().len();
    let len = agents[0].payload_len();
    let slot = |i: usize, j: usize| graph.neighbors(i).iter().position(|&k| k == j).unwrap();
    let mut h12_at_2 = vec![0.0; d];
    let mut round_graph = RoundGraph::new();
    for t in 0..inst.plan.rounds() {
        round_graph.derive(graph, dynamics, t);
        let mut shared = vec![vec![0u8; len]; 4];
        let mut own = vec![vec![vec![0u8; len]; 2]; 4];
        for (i, a) in agents.iter_mut().enumerate() {
            a.enter_round(&round_graph);
            a.compute_gradient();
            if a.sends_shared() {
                a.encode(&mut shared[i]).unwrap();
            }
            for k in 0..a.edge_targets().len() {
                let s = a.edge_targets()[k];
                a.encode_edge(s, &mut own[i][s]).unwrap();
            }
        }
        let decode = |bytes: &[u8]| -> Vec<f64> {
            bytes[..8 * d]
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
                .collect()
        };
        if t >= 5 {
            // agent 1 split the edge in round 3: the edge's own message
            let (x1, to2, to0) = (
                agents[1].x(),
                decode(&own[1][slot(1, 2)]),
                decode(&shared[1]),
            );
            let ours: Vec<f64> = x1.iter().zip(&to2).map(|(x, q)| x - q).collect();
            let theirs: Vec<f64> = x1.iter().zip(&to0).map(|(x, q)| x - q).collect();
            let gap = |u: &[f64]| {
                u.iter()
                    .zip(&h12_at_2)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            assert!(gap(&ours) < 1e-12, "round {t}: {}", gap(&ours));
            // the identity codec's reference is the last vector sent: the
            // two copies coincide again once both have had a message
            if t == 5 {
                assert!(gap(&theirs) > 1e-6, "the shared copy moved on");
            }
        }
        for (i, a) in agents.iter_mut().enumerate() {
            for (s, &j) in graph.neighbors(i).iter().enumerate() {
                if !a.edge_up(s) {
                    continue;
                }
                let bytes = match a.receives_shared(s) {
                    true => &shared[j],
                    false => &own[j][slot(j, i)],
                };
                a.absorb(s, bytes).unwrap();
                if (i, j) == (2, 1) {
                    super::super::add(&mut h12_at_2, &decode(bytes));
                }
            }
        }
        for a in &mut agents {
            a.finish_round().unwrap();
        }
    }
}

/// `Σ_i ‖x_i − x*‖²` before round 0 and after the last round.
fn first_and_last(inst: &Instance) -> Vec<(f64, f64)> {
    residuals(inst)
        .into_iter()
        .map(|r| (f64::from_bits(r[0].0), f64::from_bits(r[r.len() - 1].0)))
        .collect()
}

#[test]
fn lead_beer_and_c_gt_reach_x_star_through_outages_and_a_one_peer_graph() {
    // a copy that drifted from its sender's, or a dual or tracker sum off
    // its mean, would stall them far above x*
    let exps = experiments(&["lead", "beer", "c-gt"], TOP2);
    let outages = "[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [100, 600]\n\n\
                   [[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [800, 1100]\nevery = 3\n";
    for (graph, extra, rounds) in [
        ("kind = \"paper\"", outages, 2000),
        (
            "kind = \"hypercube\"\nagents = 8\ntime_varying = \"one-peer-hypercube\"",
            "",
            3000,
        ),
    ] {
        let inst = instance(rounds, graph, extra, &exps);
        for (name, (r0, end)) in ["lead", "beer", "c-gt"].iter().zip(first_and_last(&inst)) {
            assert!(end < 1e-8 * r0, "{graph}: {name}: {r0:e} -> {end:e}");
        }
    }
}
