//! Event-triggered sending: a suppressed message is its header alone and
//! moves no copy at either end; a trigger of scale 0 is no trigger.

use super::test_support::{each_trace, exact};
use crate::engine::Instance;
use crate::metrics::TraceRow;
use crate::wire::HEADER_LEN;

/// CP-SGD (Top-2) and Choco-SGD (Top-2) with `trigger` (TOML, or empty).
fn experiments(trigger: &str) -> String {
    let t = if trigger.is_empty() {
        String::new()
    } else {
        format!("trigger = {trigger}\n")
    };
    format!(
        "[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\n\
         compressor = {{ kind = \"top-k\", k = 2 }}\ngamma = 4.0\nomega = 0.5\neta = 0.05\n\
         alpha_x = 0.2\n{t}\n\
         [[experiment]]\nname = \"choco\"\nalgorithm = \"choco-sgd\"\n\
         compressor = {{ kind = \"top-k\", k = 2 }}\ngamma = 0.2\neta = 0.05\n{t}"
    )
}

/// The paper's problem with exact gradients on `graph` (with `extra`):
/// the instance and every experiment's rows.
fn run(rounds: u64, graph: &str, extra: &str, trigger: &str) -> (Instance, Vec<Vec<TraceRow>>) {
    let rest = format!("{extra}\n{}", experiments(trigger));
    let inst = exact("", rounds, graph, &rest);
    let traces = each_trace(&inst, |r| *r);
    (inst, traces)
}

/// The convergence columns: all but `time_s`, which this engine measures.
fn converged(traces: Vec<Vec<TraceRow>>) -> Vec<Vec<TraceRow>> {
    let mut t = traces;
    t.iter_mut().flatten().for_each(|r| r.time_s = 0.0);
    t
}

const PAPER: &str = "kind = \"paper\"";
const ONE_PEER: &str = "kind = \"hypercube\"\nagents = 8\ntime_varying = \"one-peer-hypercube\"";
const OUTAGE: &str = "[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [20, 60]\n";

#[test]
fn a_trigger_of_scale_zero_is_no_trigger_to_the_bit() {
    for (graph, extra) in [(PAPER, ""), (PAPER, OUTAGE), (ONE_PEER, "")] {
        let (_, none) = run(200, graph, extra, "");
        let (_, zero) = run(200, graph, extra, "{ scale = 0.0, power = -1.0 }");
        assert_eq!(converged(none), converged(zero), "{graph} {extra}");
    }
}

#[test]
fn a_suppressed_message_costs_exactly_its_header() {
    // a trigger no difference passes: every message of every round is a
    // header alone, with no nominal bits, and no copy ever moves (CP-SGD's
    // agents then step on gradients and their dual variables alone)
    let rounds = 30;
    let (inst, all) = run(rounds, PAPER, "", "1e30");
    let n = inst.plan.agents() as u64;
    for rows in &all {
        for r in rows {
            assert_eq!(r.bits, 0, "round {}", r.round);
            assert_eq!(r.wire_bytes, r.round * n * HEADER_LEN as u64);
        }
    }
    // a trigger that skips some: every message is either full or a header
    let (inst, some) = run(300, PAPER, OUTAGE, "{ scale = 0.1, power = -0.5 }");
    for (e, rows) in some.iter().enumerate() {
        let a = &inst.agents(e).unwrap()[0];
        let (unit, full) = (a.nominal_bits(), (HEADER_LEN + a.payload_len()) as u64);
        let last = rows.last().unwrap();
        assert_eq!(last.bits % unit, 0);
        let sent = last.bits / unit;
        let skipped_bytes = last.wire_bytes - sent * full;
        assert_eq!(skipped_bytes % HEADER_LEN as u64, 0);
        let skipped = skipped_bytes / HEADER_LEN as u64;
        assert!(
            skipped > 0 && sent > 0,
            "experiment {e}: {sent} sent, {skipped} skipped"
        );
    }
}

#[test]
fn triggered_cp_sgd_still_reaches_x_star_on_a_changing_graph() {
    // the copies of both ends stay the same through suppressed messages
    // and split edges, and Σ_i v_i stays zero: x* is still the fixed point
    let (inst, t) = run(3000, ONE_PEER, OUTAGE, "{ scale = 1e-3, power = -2.0 }");
    let a = &inst.agents(0).unwrap()[0];
    let full = (HEADER_LEN + a.payload_len()) as u64;
    let end = t[0].last().unwrap();
    assert!(end.residual < 1e-7, "r_3000 = {:e}", end.residual);
    // and it did skip messages: not every byte is in a full message
    assert!(end.wire_bytes > end.bits / a.nominal_bits() * full);
}
