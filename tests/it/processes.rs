//! The process engine: one OS process per agent over iceoryx2.

use crate::support::{
    Scratch, agent_pid, assert_clean, cpsgd, run_cpsgd, run_ok, run_prefix, run_with_watchdog,
    stderr, summary,
};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

/// Every algorithm, and every compressor kind, in one config.
fn all_kinds(graph: &str, wire: &str) -> String {
    let cp = |name: &str, comp: &str| {
        format!(
            "[[experiment]]\nname = \"{name}\"\nalgorithm = \"cp-sgd\"\ncompressor = {comp}\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n"
        )
    };
    let mut s = format!(
        "rounds = 40\nseed = 11\nwire_float = \"{wire}\"\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 8\nsamples_per_agent = 30\nnoise_variance = 0.5\n[graph]\n{graph}\n"
    );
    for (name, comp) in [
        ("cp-identity", "{ kind = \"identity\" }"),
        ("cp-top3", "{ kind = \"top-k\", k = 3 }"),
        ("cp-rand3", "{ kind = \"rand-k\", k = 3 }"),
        ("cp-2bit", "{ kind = \"b-bit\", bits = 2 }"),
        ("cp-qsgd4", "{ kind = \"qsgd\", levels = 4 }"),
        ("cp-sign", "{ kind = \"sign\" }"),
    ] {
        s += &cp(name, comp);
    }
    s += "[[experiment]]\nname = \"pd\"\nalgorithm = \"pd-sgd\"\ngamma = 4.0\nomega = 0.5\neta = 0.05\n";
    s += "[[experiment]]\nname = \"dsgd\"\nalgorithm = \"dsgd\"\neta = 0.05\n";
    s += "[[experiment]]\nname = \"dsgd-top3\"\nalgorithm = \"dsgd\"\ncompressor = { kind = \"top-k\", k = 3 }\neta = 0.05\n";
    s += "[[experiment]]\nname = \"choco-top3\"\nalgorithm = \"choco-sgd\"\ncompressor = { kind = \"top-k\", k = 3 }\ngamma = 0.2\neta = 0.05\n";
    s += "[[experiment]]\nname = \"choco-1bit\"\nalgorithm = \"choco-sgd\"\ncompressor = { kind = \"b-bit\", bits = 1 }\ngamma = 0.2\neta = 0.05\n";
    s += "[[experiment]]\nname = \"cp-time-varying\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = { scale = 2.0, power = 0.25 }\nomega = { scale = 0.25, power = 0.25 }\neta = { scale = 0.1, power = -0.25 }\nalpha_x = 0.2\n";
    s
}

fn run(cfg: &Path, out: &Path, engine: &str) {
    run_ok(cfg, out, &["--engine", engine]);
}

fn assert_same_traces(a: &Path, b: &Path) {
    let s = summary(a);
    for e in s["experiments"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        let ta = crate::support::convergence(a, name);
        let tb = crate::support::convergence(b, name);
        assert!(ta.len() > 100, "{name}: empty trace");
        assert!(
            ta == tb,
            "{name}: traces differ between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn processes_and_in_process_traces_are_byte_identical() {
    let s = Scratch::new("equiv");
    for (tag, graph, wire) in [
        ("paper", "kind = \"paper\"", "f32"),
        ("ring", "kind = \"ring\"\nagents = 5", "f32"),
        ("ring64", "kind = \"ring\"\nagents = 4", "f64"),
    ] {
        let cfg = s.write(&format!("{tag}.toml"), &all_kinds(graph, wire));
        let (p, i) = (
            s.path().join(format!("{tag}-p")),
            s.path().join(format!("{tag}-i")),
        );
        run(&cfg, &p, "processes");
        run(&cfg, &i, "in-process");
        assert_same_traces(&p, &i);
        assert_eq!(summary(&p)["engine"], "processes");
        assert_eq!(summary(&p)["transport"], "iceoryx2");
        assert_clean(&p);
        // the Unix-socket baseline: same protocol, same trajectory
        let u = s.path().join(format!("{tag}-u"));
        run_ok(&cfg, &u, &["--transport", "uds"]);
        assert_same_traces(&u, &i);
        assert_eq!(summary(&u)["transport"], "uds");
        assert_clean(&u);
        if tag == "paper" {
            // zenoh over loopback TCP: same protocol, same trajectory
            let z = s.path().join(format!("{tag}-z"));
            run_ok(&cfg, &z, &["--transport", "zenoh"]);
            assert_same_traces(&z, &i);
            assert_eq!(summary(&z)["transport"], "zenoh");
            assert_clean(&z);
        }
    }
}

#[test]
fn every_wait_strategy_gives_the_same_trajectory() {
    let s = Scratch::new("waits");
    let base = all_kinds("kind = \"ring\"\nagents = 5", "f32");
    let i = s.path().join("i");
    let cfg = s.write("base.toml", &base);
    run(&cfg, &i, "in-process");
    for wait in ["block", "spin", "spin-then-block"] {
        let cfg = s.write(
            &format!("{wait}.toml"),
            &format!("{base}[runtime]\nwait = \"{wait}\"\n"),
        );
        let p = s.path().join(wait);
        run(&cfg, &p, "processes");
        assert_same_traces(&p, &i);
        assert_clean(&p);
    }
}

/// A `cpsgd bench` report's case, as written.
fn bench_case(topology: &str, transport: &str, wait: &str, p50: f64) -> Value {
    serde_json::json!({
        "topology": topology, "payload_bytes": 64, "transport": transport, "wait": wait,
        "rounds": 2000, "rounds_per_second": 1e6, "round_time_p50_us": p50,
        "round_time_p99_us": p50, "message_p50_us": p50
    })
}

#[test]
fn the_transport_benchmark_measures_a_selection_and_compares() {
    let s = Scratch::new("bench");
    // a baseline claiming impossible speed for iceoryx2, naming a case
    // this run would measure but does not know, and one it was not to run
    let baseline = serde_json::json!({
        "cpsgd_version": "0", "cores": 2, "ratios": [],
        "cases": [
            bench_case("pingpong", "iceoryx2", "spin-then-block", 1e-6),
            bench_case("pingpong", "uds", "spin-then-block", 1.0),
            bench_case("paper", "uds", "block", 1.0),
        ]
    });
    let base = s.write("baseline.json", &baseline.to_string());
    let out = s.path().join("bench.json");
    let o = run_cpsgd(&[
        "bench",
        "--quick",
        "--repeat",
        "1",
        "--topology",
        "pingpong",
        "--payload",
        "64",
        "--out",
        out.to_str().unwrap(),
        "--compare",
        base.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("1 figure(s) regressed"), "{err}");
    assert!(
        err.contains("pingpong/64B/iceoryx2/spin-then-block: median round time"),
        "{err}"
    );
    assert!(err.contains("1 case(s) of"), "{err}");
    assert!(err.contains("pingpong/64B/uds/spin-then-block"), "{err}");
    assert!(!err.contains("paper/"), "{err}");
    // the report is written before the comparison, whole
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let cases = r["cases"].as_array().unwrap();
    let kinds: Vec<_> = cases
        .iter()
        .map(|c| {
            format!(
                "{}/{}",
                c["transport"].as_str().unwrap(),
                c["wait"].as_str().unwrap()
            )
        })
        .collect();
    // the test build carries zenoh
    assert_eq!(
        kinds,
        [
            "iceoryx2/spin-then-block",
            "iceoryx2/block",
            "uds/block",
            "zenoh/block"
        ]
    );
    for c in cases {
        assert_eq!(
            (c["topology"].as_str(), c["payload_bytes"].as_u64()),
            (Some("pingpong"), Some(64))
        );
        assert_eq!(c["rounds"], 2000, "--quick: a tenth of 20000");
        let (p50, p99) = (
            c["round_time_p50_us"].as_f64().unwrap(),
            c["round_time_p99_us"].as_f64().unwrap(),
        );
        assert!(p50 > 0.0 && p99 >= p50, "{c}");
        assert!(c["rounds_per_second"].as_f64().unwrap() > 0.0, "{c}");
        // the agents run on this host: their CPU is always read
        for key in ["cores_busy", "orchestrator_cores_busy"] {
            let busy = c[key].as_f64();
            assert!(
                busy.is_some_and(|b| b.is_finite() && b > 0.0),
                "{key} of {c}"
            );
        }
    }
    // one row of ratios, each the quotient of the report's own medians
    let p50 = |i: usize| cases[i]["round_time_p50_us"].as_f64().unwrap();
    let ratios = r["ratios"].as_array().unwrap();
    assert_eq!(ratios.len(), 1, "{ratios:?}");
    let row = &ratios[0];
    assert_eq!(
        (row["topology"].as_str(), row["payload_bytes"].as_u64()),
        (Some("pingpong"), Some(64))
    );
    // (within a few ulps: JSON's decimal digits are read back best-effort)
    let is = |key: &str, want: f64| {
        let got = row[key].as_f64().unwrap_or(f64::NAN);
        assert!(
            (got - want).abs() <= 1e-12 * want,
            "{key}: {got}, want {want}"
        );
    };
    is("uds_over_iceoryx2_p50", p50(2) / p50(0));
    is("zenoh_over_iceoryx2_p50", p50(3) / p50(0));
    // no --mpi: no MPI cases, no ratio to them
    assert!(r.get("mpi").is_none(), "{r}");
    assert!(row.get("iceoryx2_over_mpi_shm_p50").is_none(), "{row}");
    // the cases the baseline has no figures for are named, not failed
    let said = String::from_utf8_lossy(&o.stdout);
    assert_eq!(said.matches("not compared").count(), 3, "{said}");
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let s = Scratch::new("concurrent");
    let text = all_kinds("kind = \"paper\"", "f32").replace("rounds = 40", "rounds = 300");
    let a_cfg = s.write("a.toml", &text);
    let b_cfg = s.write("b.toml", &text.replace("seed = 11", "seed = 12"));
    let start = |cfg: &Path, out: &Path| {
        let mut c = cpsgd();
        c.args([
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        c
    };
    let (pa, pb) = (s.path().join("a-p"), s.path().join("b-p"));
    let ta = {
        let c = start(&a_cfg, &pa);
        std::thread::spawn(move || run_with_watchdog(c, crate::support::WATCHDOG))
    };
    let ob = run_with_watchdog(start(&b_cfg, &pb), crate::support::WATCHDOG);
    let oa = ta.join().unwrap();
    assert!(oa.status.success(), "{}", stderr(&oa));
    assert!(ob.status.success(), "{}", stderr(&ob));
    assert_ne!(run_prefix(&pa), run_prefix(&pb));
    let (ia, ib) = (s.path().join("a-i"), s.path().join("b-i"));
    run(&a_cfg, &ia, "in-process");
    run(&b_cfg, &ib, "in-process");
    assert_same_traces(&pa, &ia);
    assert_same_traces(&pb, &ib);
    assert_clean(&pa);
    assert_clean(&pb);
}

#[test]
fn histograms_hold_one_sample_per_agent_per_round() {
    use base64::Engine as _;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let s = Scratch::new("hist");
    let cfg = s.write(
        "h.toml",
        &all_kinds("kind = \"paper\"", "f32").replace("rounds = 40", "rounds = 75"),
    );
    let out = s.path().join("out");
    run(&cfg, &out, "processes");
    let sum = summary(&out);
    for e in sum["experiments"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        assert_eq!(e["latency"]["round_time"]["count"], 6 * 75, "{name}");
        assert_eq!(e["latency"]["exchange"]["count"], 6 * 75, "{name}");
        // every directed edge of the paper graph (8 edges) once per round
        assert_eq!(e["latency"]["message"]["count"], 16 * 75, "{name}");
        for key in ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"] {
            assert!(
                e["latency"]["round_time"][key].as_f64().unwrap() > 0.0,
                "{name}.{key}"
            );
        }
        assert!(e["rounds_per_second"].as_f64().unwrap() > 0.0);
        for (file, tags, per_tag) in [
            ("round_time.hlog", 6, 75),
            ("message.hlog", 16, 75),
            ("phases.hlog", 30, 75),
        ] {
            let bytes = std::fs::read(out.join(name).join(file)).unwrap();
            let mut de = Deserializer::new();
            let mut seen = 0;
            for entry in IntervalLogIterator::new(&bytes) {
                if let LogEntry::Interval(h) = entry.expect("a valid interval log") {
                    let raw = base64::engine::general_purpose::STANDARD
                        .decode(h.encoded_histogram())
                        .unwrap();
                    let hist: hdrhistogram::Histogram<u64> = de.deserialize(&mut &raw[..]).unwrap();
                    assert_eq!(hist.len(), per_tag, "{name}/{file}: {:?}", h.tag());
                    seen += 1;
                }
            }
            assert_eq!(seen, tags, "{name}/{file}");
        }
    }
    assert_clean(&out);
}

#[test]
fn a_killed_agent_fails_the_run_and_leaves_nothing_behind() {
    let s = Scratch::new("kill");
    let cfg = s.write(
        "long.toml",
        "rounds = 10000000\nseed = 1\nlog_every = 1000\n[problem]\nkind = \"logistic-nonconvex\"\nsamples_per_agent = 20\n[graph]\nkind = \"paper\"\n[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n",
    );
    let out = s.path().join("out");
    // wait (bounded) until the agents are running and have logged rounds
    let child = crate::support::start_run(&cfg, &out, &[], "cp", 3, 6);
    let victim = agent_pid(&out, 2).unwrap();
    // SAFETY: killing a process this test started (through cpsgd).
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let killed_at = Instant::now();
    let o = crate::support::finish(child, Duration::from_secs(120));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("agent 2") && err.contains("SIGKILL"), "{err}");
    // bounded, not timed: far above what it takes, far below a hang
    assert!(killed_at.elapsed() < Duration::from_secs(60));
    let sum = summary(&out);
    assert_eq!(sum["partial"], true);
    assert_clean(&out);
}

#[test]
fn cpsgd_alone_runs_its_agents_without_cpsgd_node() {
    // `cargo run --bin cpsgd` builds no cpsgd-node: cpsgd becomes the agent
    let s = Scratch::new("alone");
    let bin = s.path().join("cpsgd");
    std::fs::copy(crate::support::cpsgd_bin(), &bin).unwrap();
    let cfg = s.write("paper.toml", &all_kinds("kind = \"paper\"", "f32"));
    let (p, i) = (s.path().join("p"), s.path().join("i"));
    let mut c = std::process::Command::new(&bin);
    c.args([
        "run",
        cfg.to_str().unwrap(),
        "--out",
        p.to_str().unwrap(),
        "-q",
    ]);
    let o = run_with_watchdog(c, crate::support::WATCHDOG);
    assert!(o.status.success(), "{}", stderr(&o));
    run(&cfg, &i, "in-process");
    assert_same_traces(&p, &i);
    assert_clean(&p);
}

/// configs/related.toml (every method with Top-2 and 2-bit on a modelled
/// link), shortened: the process engine's traces equal the in-process
/// engine's on every convergence column, and the summary says what each
/// method sends and where its analysis does not cover the compressor.
#[test]
fn the_related_methods_give_the_same_traces_on_both_engines() {
    let s = Scratch::new("related");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/related.toml");
    let (p, i) = (s.path().join("p"), s.path().join("i"));
    run_ok(&cfg, &p, &["--engine", "processes", "--rounds", "150"]);
    run_ok(&cfg, &i, &["--engine", "in-process", "--rounds", "150"]);
    assert_same_traces(&p, &i);
    assert_clean(&p);
    let sp = summary(&p);
    let experiments = sp["experiments"].as_array().unwrap();
    assert_eq!(experiments.len(), 16);
    for e in experiments {
        let name = e["name"].as_str().unwrap();
        assert_eq!(e["status"], "ok", "{name}");
        assert_eq!(e["rounds_completed"], 150, "{name}");
        let method = name.rsplit_once('-').unwrap().0;
        let (rate, with_messages, vectors) = match method {
            "LEAD" => (1.0, 149, 1),
            "SPARQ-SGD" => (0.5, 75, 1),
            "BEER" | "C-GT" => (1.0, 150, 2),
            _ => (1.0, 150, 1),
        };
        assert_eq!(e["messages_per_round"].as_f64(), Some(rate), "{name}");
        assert_eq!(e["rounds_with_messages"], with_messages, "{name}");
        assert_eq!(e["vectors_per_message"], vectors, "{name}");
        // Top-2 and 2-bit are biased and contractive: outside LEAD's
        // analysis, and outside DSGD's and PD-SGD's, which have none
        let outside = matches!(method, "LEAD" | "DSGD" | "PD-SGD");
        assert_eq!(e["outside_theory"].is_string(), outside, "{name}: {e}");
    }
}
