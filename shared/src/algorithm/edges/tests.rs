//! The algorithms on graphs that change: convergence to `x*` itself (which
//! needs consistent copies and an exact dual sum), and the ledger.

use crate::algorithm::test_support::{each_trace, exact};
use crate::engine::Instance;
use crate::metrics::TraceRow;

const CP_SGD: &str = r#"
[[experiment]]
name = "cp"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2
"#;

const OTHERS: &str = r#"
[[experiment]]
name = "dsgd"
algorithm = "dsgd"
eta = 0.05

[[experiment]]
name = "pd"
algorithm = "pd-sgd"
gamma = 4.0
omega = 0.5
eta = 0.05

[[experiment]]
name = "choco"
algorithm = "choco-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 0.2
eta = 0.05
"#;

/// Exact gradients on the paper's problem, `graph` and `extra` keys:
/// the instance and every experiment's rows.
fn run(rounds: u64, graph: &str, extra: &str, experiments: &str) -> (Instance, Vec<Vec<TraceRow>>) {
    let inst = exact("", rounds, graph, &format!("{extra}\n{experiments}"));
    let traces = each_trace(&inst, |r| *r);
    (inst, traces)
}

const ONE_PEER: &str = "kind = \"hypercube\"\nagents = 8\ntime_varying = \"one-peer-hypercube\"";

#[test]
fn cp_sgd_reaches_x_star_on_a_one_peer_hypercube() {
    // Σ_i v_i = 0 is what makes x* the fixed point: a copy that drifted or
    // a dual sum off zero would stall the residual far above this
    let (_, t) = run(3000, ONE_PEER, "", CP_SGD);
    let end = t[0].last().unwrap();
    assert!(end.residual < 1e-7, "r_3000 = {:e}", end.residual);
    assert!(end.residual < 1e-3 * t[0][1000].residual);
}

#[test]
fn cp_sgd_reaches_x_star_through_an_outage() {
    // edge 0-1 of the paper graph is down in rounds [100, 600), and every
    // third round of [800, 1100): both ends split it off in round 100
    let outages = "[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [100, 600]\n\n\
                   [[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [800, 1100]\nevery = 3\n";
    let (_, t) = run(2000, "kind = \"paper\"", outages, CP_SGD);
    let end = t[0].last().unwrap();
    assert!(end.residual < 1e-7, "r_2000 = {:e}", end.residual);
}

#[test]
fn every_algorithm_converges_on_a_one_peer_hypercube_and_random_edges() {
    for graph in [
        ONE_PEER.to_string(),
        // some agents are left without an edge in some rounds
        "kind = \"hypercube\"\nagents = 8\ntime_varying = { edge_probability = 0.3 }".into(),
    ] {
        let (_, t) = run(1500, &graph, "", OTHERS);
        for (e, rows) in t.iter().enumerate() {
            let (r0, end) = (rows[0].residual, rows.last().unwrap().residual);
            assert!(
                end < 1e-2 * r0,
                "{graph}: experiment {e}: {r0:e} -> {end:e}"
            );
        }
    }
}

#[test]
fn a_one_peer_round_sends_one_message_per_agent() {
    // round 0: each agent's one edge still uses the shared message; from
    // round 1 each edge up has missed a round and gets its own message
    let (inst, t) = run(12, ONE_PEER, "", &format!("{CP_SGD}{OTHERS}"));
    let msg = |e: usize| {
        let a = &inst.agents(e).unwrap()[0];
        (
            a.nominal_bits(),
            (crate::wire::HEADER_LEN + a.payload_len()) as u64,
        )
    };
    for (e, rows) in t.iter().enumerate() {
        let (bits, wire) = msg(e);
        for r in rows {
            assert_eq!(
                (r.bits, r.wire_bytes),
                (8 * r.round * bits, 8 * r.round * wire)
            );
        }
    }
}

#[test]
fn an_outage_removes_exactly_its_messages() {
    // ring of 4: edge 1-2 is down in rounds [3, 5); DSGD sends one shared
    // message per agent with an edge up; CP-SGD's ends 1 and 2 split the
    // edge off and from round 5 send it a message of its own
    let outage = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [3, 5]\n";
    let exps = format!("{CP_SGD}{OTHERS}");
    let (inst, t) = run(8, "kind = \"ring\"\nagents = 4", outage, &exps);
    let unit = inst.agents(0).unwrap()[0].nominal_bits();
    let dsgd = &t[1];
    let cp = &t[0];
    // DSGD: 4 messages a round, all agents keep an edge
    for r in dsgd {
        assert_eq!(r.bits, 4 * r.round * 32 * 10);
    }
    // CP-SGD: 4 shared messages every round, plus 2 from round 5 on
    let messages = |k: u64| 4 * k + 2 * k.saturating_sub(5);
    for r in cp {
        assert_eq!(r.bits, messages(r.round) * unit, "round {}", r.round);
    }
}
