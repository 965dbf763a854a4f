//! Graphs that change from round to round, on real processes: the same
//! trajectory and ledger as in-process, and no message on a down edge.

use crate::support::{Scratch, assert_clean, run_cpsgd, stderr, summary};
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

fn run(cfg: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = run_cpsgd(&args);
    assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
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
    }
}
