//! Graphs that change from round to round, on real processes: the same
//! trajectory and ledger as in-process, and no message on a down edge.

use crate::support::{Scratch, assert_clean, run_ok as run, summary};
use std::path::Path;

/// CP-SGD, PD-SGD, DSGD and Choco-SGD on `graph`, with `extra` keys.
pub fn config(graph: &str, extra: &str, rounds: u64) -> String {
    format!(
        "rounds = {rounds}\nseed = 5\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 8\n\
         samples_per_agent = 30\nnoise_variance = 0.5\n[graph]\n{graph}\n{extra}\n\
         [[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = {{ kind = \"top-k\", k = 3 }}\n\
         gamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n\
         [[experiment]]\nname = \"pd\"\nalgorithm = \"pd-sgd\"\ngamma = 4.0\nomega = 0.5\neta = 0.05\n\
         [[experiment]]\nname = \"dsgd\"\nalgorithm = \"dsgd\"\ncompressor = {{ kind = \"b-bit\", bits = 2 }}\neta = 0.05\n\
         [[experiment]]\nname = \"choco\"\nalgorithm = \"choco-sgd\"\ncompressor = {{ kind = \"rand-k\", k = 3 }}\n\
         gamma = 0.2\neta = 0.05\n"
    )
}

fn assert_same_convergence(a: &Path, b: &Path) {
    for e in ["cp", "pd", "dsgd", "choco"] {
        let (ta, tb) = (
            crate::support::convergence(a, e),
            crate::support::convergence(b, e),
        );
        assert!(ta.lines().count() > 20, "{e}: short trace");
        assert!(ta == tb, "{e}: {} and {} differ", a.display(), b.display());
    }
}

#[test]
fn a_changing_graph_gives_the_same_trajectory_in_both_engines() {
    let s = Scratch::new("dynamics-equiv");
    let outage = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [5, 15]\n\n\
                  [[dynamics.link_down]]\nbetween = [0, 4]\nrounds = [3, 30]\nevery = 4\n";
    // Unix sockets and zenoh once: their path differs (recipients only); the runs
    // stay few, beside the other process tests on a 2-core host
    for (tag, graph, extra, transports) in [
        (
            "one-peer",
            "kind = \"hypercube\"\nagents = 8\ntime_varying = \"one-peer-hypercube\"",
            "",
            &["iceoryx2", "uds"][..],
        ),
        (
            "matching",
            "kind = \"paper\"\ntime_varying = \"random-matching\"",
            "",
            &["iceoryx2"][..],
        ),
        (
            "edges",
            "kind = \"ring\"\nagents = 5\ntime_varying = { edge_probability = 0.6 }",
            outage,
            // zenoh addresses a split edge's own message to its neighbour
            &["iceoryx2", "zenoh"][..],
        ),
        // outages alone, on modelled links: links gate rounds, never the math
        (
            "links",
            "kind = \"ring\"\nagents = 5",
            &format!("{outage}\n[network]\nlatency_us = 50\nbandwidth_mbps = 100\n"),
            &["iceoryx2"][..],
        ),
    ] {
        let cfg = s.write(&format!("{tag}.toml"), &config(graph, extra, 30));
        let i = s.path().join(format!("{tag}-i"));
        run(&cfg, &i, &["--engine", "in-process"]);
        for transport in transports {
            let p = s.path().join(format!("{tag}-{transport}"));
            run(
                &cfg,
                &p,
                &["--engine", "processes", "--transport", transport],
            );
            assert_same_convergence(&p, &i);
            assert_clean(&p);
        }
    }
}

#[test]
fn a_down_edge_carries_no_message_in_its_rounds() {
    // ring 0-1-2-3-0, edge 1-2 down in rounds [3, 5) of 8: 4·8 − 2 edge
    // rounds, each one message each way. Every agent keeps an edge, so
    // DSGD publishes 4 shared messages a round; CP-SGD's agents 1 and 2
    // split the edge off and from round 5 on send it one of its own.
    let s = Scratch::new("dynamics-ledger");
    let outage = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [3, 5]\n";
    let cfg = s.write(
        "ring.toml",
        &config("kind = \"ring\"\nagents = 4", outage, 8),
    );
    let out = s.path().join("out");
    run(&cfg, &out, &["--engine", "processes"]);
    assert_clean(&out);
    let sum = summary(&out);
    let exps = sum["experiments"].as_array().unwrap();
    let of = |name: &str| exps.iter().find(|e| e["name"] == name).unwrap();
    for (name, published) in [("cp", 4 * 8 + 2 * 3), ("dsgd", 4 * 8), ("pd", 4 * 8)] {
        let e = of(name);
        let msg = e["message_bytes"].as_u64().unwrap();
        assert_eq!(e["bytes_delivered"].as_u64(), Some(2 * 30 * msg), "{name}");
        assert_eq!(
            e["bytes_published"].as_u64(),
            Some(published * msg),
            "{name}"
        );
        assert_eq!(e["wire_bytes"].as_u64(), Some(published * msg), "{name}");
        // the trace says which edges were up: all 4 but in rounds 3 and 4
        // (rows 4 and 5, each after its round); row 0 follows no round
        let edges = column(&out, name, "active_edges");
        let want: Vec<f64> = (0..=8u64)
            .map(|k| match k {
                0 => 0.0,
                4 | 5 => 3.0,
                _ => 4.0,
            })
            .collect();
        assert_eq!(edges, want, "{name}");
    }
}

/// CP-SGD and Choco-SGD on the paper graph, each with a trigger that
/// suppresses some of their messages.
fn triggered(extra: &str, rounds: u64) -> String {
    let trigger = "trigger = { scale = 0.05, power = 0.0 }\n";
    format!(
        "rounds = {rounds}\nseed = 5\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 8\n\
         samples_per_agent = 30\nnoise_variance = 0.5\n[graph]\nkind = \"paper\"\n{extra}\n\
         [[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = {{ kind = \"top-k\", k = 3 }}\n\
         gamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n{trigger}\
         [[experiment]]\nname = \"choco\"\nalgorithm = \"choco-sgd\"\ncompressor = {{ kind = \"rand-k\", k = 3 }}\n\
         gamma = 0.2\neta = 0.05\n{trigger}"
    )
}

/// The last row's messages: (full, suppressed), from its bits and wire
/// bytes (a suppressed message is its 40-byte header alone, 0 bits).
fn messages(out: &Path, e: &str, unit_bits: u64, full_bytes: u64) -> (u64, u64) {
    let trace = std::fs::read_to_string(out.join(e).join("trace.csv")).unwrap();
    let last: Vec<u64> = trace
        .lines()
        .last()
        .unwrap()
        .split(',')
        .skip(6)
        .take(2)
        .map(|v| v.parse().unwrap())
        .collect();
    let (bits, wire) = (last[0], last[1]);
    assert_eq!(bits % unit_bits, 0, "{e}");
    let full = bits / unit_bits;
    let header = shared::wire::HEADER_LEN as u64;
    assert_eq!((wire - full * full_bytes) % header, 0, "{e}");
    (full, (wire - full * full_bytes) / header)
}

#[test]
fn a_trigger_gives_the_same_trajectory_and_ledger_in_both_engines() {
    let s = Scratch::new("dynamics-trigger");
    let cfg = s.write("t.toml", &triggered("", 30));
    let (i, p) = (s.path().join("i"), s.path().join("p"));
    run(&cfg, &i, &["--engine", "in-process"]);
    run(&cfg, &p, &["--engine", "processes"]);
    assert_clean(&p);
    let sum = summary(&p);
    for (e, unit, full_bytes) in [
        ("cp", 3 * (32 + 3), 40 + 12 + 2),
        ("choco", 3 * (32 + 3), 40 + 12 + 2),
    ] {
        let (ta, tb) = (
            crate::support::convergence(&p, e),
            crate::support::convergence(&i, e),
        );
        assert!(ta == tb, "{e}: the engines differ");
        // 6 agents, 30 rounds: one message each, full or a header alone
        let (full, skipped) = messages(&p, e, unit, full_bytes);
        assert_eq!(full + skipped, 6 * 30, "{e}");
        assert!(
            full > 0 && skipped > 0,
            "{e}: {full} full, {skipped} suppressed"
        );
        let exp = sum["experiments"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["name"] == e)
            .unwrap();
        let wire = full * full_bytes + skipped * 40;
        assert_eq!(exp["wire_bytes"].as_u64(), Some(wire), "{e}");
        assert_eq!(exp["bytes_published"].as_u64(), Some(wire), "{e}");
        // the trace and the summary count the suppressed messages too
        for out in [&i, &p] {
            let counted = column(out, e, "messages_skipped");
            assert_eq!(counted.last(), Some(&(skipped as f64)), "{e}");
            assert!(
                counted.windows(2).all(|w| w[0] <= w[1]),
                "{e}: not cumulative"
            );
        }
        assert_eq!(exp["messages_skipped"].as_u64(), Some(skipped), "{e}");
    }
}

/// Column `name` of experiment `e`'s trace, by its header.
fn column(out: &Path, e: &str, name: &str) -> Vec<f64> {
    let trace = std::fs::read_to_string(out.join(e).join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let at = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_straggler_slows_the_rounds_not_the_math() {
    // agent 2 computes 3 times longer and sleeps 5 ms more every round:
    // each of its 20 rounds takes at least 5 ms, so the run's clock reads
    // at least 0.1 s at its end in both engines (a lower bound only)
    let s = Scratch::new("dynamics-straggler");
    let straggler = "[[dynamics.straggler]]\nagent = 2\nslowdown = 3.0\n\
                     delay_us = { distribution = \"constant\", value = 5000 }\n";
    let cfg = s.write("s.toml", &triggered(straggler, 20));
    let (i, p) = (s.path().join("i"), s.path().join("p"));
    run(&cfg, &i, &["--engine", "in-process"]);
    run(&cfg, &p, &["--engine", "processes"]);
    assert_clean(&p);
    for e in ["cp", "choco"] {
        let (ta, tb) = (
            crate::support::convergence(&p, e),
            crate::support::convergence(&i, e),
        );
        assert!(ta == tb, "{e}: the engines differ");
        for out in [&i, &p] {
            let time = column(out, e, "time_s");
            let rounds = column(out, e, "round");
            for (k, t) in rounds.iter().zip(&time) {
                assert!(*t >= k * 5e-3, "{e} {}: round {k} at {t} s", out.display());
            }
        }
    }
}

#[test]
fn every_dynamic_together_gives_the_same_run_in_both_engines() {
    // a ring whose edges are each up with probability 0.6, two outages, a
    // straggler, and triggers on CP-SGD and Choco-SGD, all at once
    let s = Scratch::new("dynamics-all");
    let extra = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [5, 15]\n\n\
                 [[dynamics.link_down]]\nbetween = [0, 4]\nrounds = [3, 30]\nevery = 4\n\n\
                 [[dynamics.straggler]]\nagent = 3\nslowdown = 2.0\n\
                 delay_us = { distribution = \"uniform\", min = 200, max = 400 }\n";
    let trigger = "trigger = { scale = 0.05, power = 0.0 }\n";
    let mut cfg = config(
        "kind = \"ring\"\nagents = 5\ntime_varying = { edge_probability = 0.6 }",
        extra,
        30,
    );
    // the trigger on the two algorithms that take one
    cfg = cfg
        .replace("alpha_x = 0.2\n", &format!("alpha_x = 0.2\n{trigger}"))
        .replace(
            "gamma = 0.2\neta = 0.05\n",
            &format!("gamma = 0.2\neta = 0.05\n{trigger}"),
        );
    assert_eq!(cfg.matches("trigger").count(), 2);
    let cfg = s.write("all.toml", &cfg);
    let (i, p) = (s.path().join("i"), s.path().join("p"));
    run(&cfg, &i, &["--engine", "in-process"]);
    run(&cfg, &p, &["--engine", "processes"]);
    assert_clean(&p);
    // every convergence column, active_edges and messages_skipped included
    assert_same_convergence(&p, &i);
    for e in ["cp", "pd", "dsgd", "choco"] {
        let edges = column(&p, e, "active_edges");
        assert!(edges[1..].iter().all(|&k| k <= 5.0), "{e}: {edges:?}");
        assert!(
            edges[1..].windows(2).any(|w| w[0] != w[1]),
            "{e}: the graph never changed"
        );
        let skipped = *column(&p, e, "messages_skipped").last().unwrap();
        match e {
            "cp" | "choco" => assert!(skipped > 0.0, "{e}: the trigger never fired"),
            _ => assert_eq!(skipped, 0.0, "{e}"),
        }
    }
    // the page shows the changing graph and what the triggers saved
    let page = std::fs::read_to_string(p.join("index.html")).unwrap();
    for want in [
        "edges_per_round.svg",
        "bits_saved.svg",
        "the graph changes",
        "each edge up with probability 0.6; 2 link outages",
        "messages the trigger suppressed",
        "assumes a fixed connected graph",
    ] {
        assert!(page.contains(want), "the page lacks {want:?}");
    }
}

/// LEAD, BEER, C-GT and SPARQ-SGD (with its trigger) on `graph`.
fn methods_config(graph: &str, extra: &str, rounds: u64) -> String {
    format!(
        "rounds = {rounds}\nseed = 5\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 8\n\
         samples_per_agent = 30\nnoise_variance = 0.5\n[graph]\n{graph}\n{extra}\n\
         [[experiment]]\nname = \"lead\"\nalgorithm = \"lead\"\ncompressor = {{ kind = \"top-k\", k = 3 }}\n\
         eta = 0.05\ngamma = 1.0\nalpha = 0.05\n\
         [[experiment]]\nname = \"beer\"\nalgorithm = \"beer\"\ncompressor = {{ kind = \"rand-k\", k = 3 }}\n\
         eta = 0.05\ngamma = 0.3\n\
         [[experiment]]\nname = \"c-gt\"\nalgorithm = \"c-gt\"\ncompressor = {{ kind = \"b-bit\", bits = 2 }}\n\
         eta = 0.05\ngamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2\n\
         [[experiment]]\nname = \"sparq\"\nalgorithm = \"sparq-sgd\"\ncompressor = {{ kind = \"top-k\", k = 3 }}\n\
         eta = 0.05\ngamma = 0.5\nsync_every = 2\ntrigger = {{ scale = 0.05, power = 0.0 }}\n"
    )
}

#[test]
fn lead_beer_c_gt_and_sparq_follow_a_changing_graph_in_both_engines() {
    // their per-edge copies on a ring whose edges are each up with
    // probability 0.6, and through outages, few rounds: one process run
    let s = Scratch::new("dynamics-methods");
    let extra = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [3, 9]\n\n\
                 [[dynamics.link_down]]\nbetween = [0, 4]\nrounds = [2, 20]\nevery = 3\n";
    let cfg = s.write(
        "methods.toml",
        &methods_config(
            "kind = \"ring\"\nagents = 5\ntime_varying = { edge_probability = 0.6 }",
            extra,
            20,
        ),
    );
    let (i, p) = (s.path().join("i"), s.path().join("p"));
    run(&cfg, &i, &["--engine", "in-process"]);
    run(&cfg, &p, &["--engine", "processes"]);
    assert_clean(&p);
    for e in ["lead", "beer", "c-gt", "sparq"] {
        let (ti, tp) = (
            crate::support::convergence(&i, e),
            crate::support::convergence(&p, e),
        );
        assert!(ti.lines().count() > 15, "{e}: short trace");
        assert!(ti == tp, "{e}: the engines differ");
        let edges = column(&p, e, "active_edges");
        assert!(
            edges[1..].windows(2).any(|w| w[0] != w[1]),
            "{e}: the graph never changed"
        );
    }
}
