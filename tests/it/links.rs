//! Modelled links: the process engine's gate, the in-process engine's
//! modelled clock, and that neither changes the math.

use crate::support::{Scratch, assert_clean, convergence, run_cpsgd, run_ok, stderr, summary};
use serde_json::Value;
use std::path::Path;

const CONFIG: &str = r#"
rounds = 30
seed = 5
[problem]
kind = "logistic-nonconvex"
dim = 20
samples_per_agent = 20
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "cp"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 3 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2
[[experiment]]
name = "dsgd"
algorithm = "dsgd"
eta = 0.05
"#;

// 10 Mbit/s and 2 ms: a round takes milliseconds of modelled link time
const NETWORK: &str = "[network]\nlatency_us = 2000\nbandwidth_mbps = 10\ncompute_us = 40\n";

/// [`run_ok`], and the run's summary.
fn run(cfg: &Path, out: &Path, extra: &[&str]) -> Value {
    run_ok(cfg, out, extra);
    summary(out)
}

/// (round, time_s) of every row of a trace.
fn times(out: &Path, experiment: &str) -> Vec<(u64, f64)> {
    let text = std::fs::read_to_string(out.join(experiment).join("trace.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[8].parse().unwrap())
        })
        .collect()
}

#[test]
fn links_change_the_time_and_never_the_math_in_both_engines_and_transports() {
    let s = Scratch::new("links");
    let plain = s.write("plain.toml", CONFIG);
    let net = s.write("net.toml", &format!("{CONFIG}{NETWORK}"));
    let dir = |n: &str| s.path().join(n);
    let a = run(&plain, &dir("a"), &["--engine", "in-process"]);
    let b = run(&net, &dir("b"), &["--engine", "in-process"]);
    let c = run(&net, &dir("c"), &["--engine", "processes"]);
    let _ = run(
        &net,
        &dir("u"),
        &["--engine", "processes", "--transport", "uds"],
    );
    let _ = run(&plain, &dir("p"), &["--engine", "processes"]);
    for (e, exp) in ["cp", "dsgd"].iter().enumerate() {
        let want = convergence(&dir("a"), exp);
        assert!(want.lines().count() == 32, "{exp}: {want}");
        for o in ["b", "c", "u", "p"] {
            assert_eq!(convergence(&dir(o), exp), want, "{exp}: {o} differs from a");
        }
        let bytes = a["experiments"][e]["message_bytes"].as_u64().unwrap();
        // one message on an idle 10 Mbit/s link, in ns, rounded up as the model does
        let tx = (bytes * 8 * 1_000_000_000).div_ceil(10_000_000);
        let link = tx + 2_000_000;
        // in-process, compute fixed: every round is exactly compute + link
        for (k, t) in times(&dir("b"), exp) {
            let want = (k * (40_000 + link)) as f64 / 1e9;
            assert!(
                (t - want).abs() <= want * 1e-12,
                "{exp} round {k}: {t} != {want}"
            );
        }
        // processes: no round completes before its modelled bound
        for o in ["c", "u"] {
            for (k, t) in times(&dir(o), exp) {
                let bound = (k * link) as f64 / 1e9;
                assert!(
                    t >= bound * (1.0 - 1e-9),
                    "{o} {exp} round {k}: {t} < {bound}"
                );
            }
        }
        // measured time without a network too
        let last = times(&dir("p"), exp).last().copied().unwrap();
        assert!(last.1 > 0.0, "{last:?}");
        for sum in [&b, &c] {
            let x = &sum["experiments"][e];
            assert_eq!(x["links"]["bytes_per_directed_edge"], bytes * 30);
            let util = x["links"]["busiest_link_utilisation"].as_f64().unwrap();
            assert!(util > 0.0 && util <= 1.0, "{util}");
            assert!(x["time_s"].as_f64().unwrap() >= (30 * link) as f64 / 1e9);
        }
        assert!(a["experiments"][e].get("links").is_none());
    }
    assert_eq!(b["network"]["bandwidth_mbps"], 10.0);
    assert!(a.get("network").is_none());
    for o in ["c", "u", "p"] {
        assert_clean(&dir(o));
    }
}

#[test]
fn bad_network_values_exit_2_naming_the_key() {
    let s = Scratch::new("links-bad");
    for (table, key) in [
        ("bandwidth_mbps = 0", "network.bandwidth_mbps"),
        ("bandwidth_mbps = 1\nmedium = \"mesh\"", "network.medium"),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 2]",
            "network.link[0].between",
        ),
    ] {
        let cfg = s.write("bad.toml", &format!("{CONFIG}[network]\n{table}\n"));
        let o = run_cpsgd(&["check", cfg.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{table}");
        assert!(stderr(&o).contains(key), "{table}: {}", stderr(&o));
    }
}
