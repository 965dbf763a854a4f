//! The command line: run, check, exit codes, output files.

use crate::support::{Scratch, run_cfg, run_cpsgd, run_ok, stderr};
use serde_json::Value;

const SMALL: &str = r#"
rounds = 50
seed = 7
[problem]
kind = "logistic-nonconvex"
dim = 6
samples_per_agent = 30
noise_variance = 0.5
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "cp"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2
[[experiment]]
name = "choco"
algorithm = "choco-sgd"
compressor = { kind = "b-bit", bits = 2 }
gamma = 0.2
eta = 0.05
"#;

#[test]
fn in_process_run_writes_traces_and_summary() {
    let s = Scratch::new("run");
    let cfg = s.write("small.toml", SMALL);
    let out = s.path().join("out");
    run_ok(&cfg, &out, &["--engine", "in-process"]);
    for name in ["cp", "choco"] {
        let trace = std::fs::read_to_string(out.join(name).join("trace.csv")).unwrap();
        let mut lines = trace.lines();
        assert_eq!(
            lines.next().unwrap(),
            "round,residual,min_residual,consensus_error,grad_norm_sq,suboptimality,bits,wire_bytes,time_s,active_edges,messages_skipped,train_loss,test_loss,test_accuracy"
        );
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), 51, "rounds 0..=50");
        assert!(rows[0].starts_with("0,") && rows[50].starts_with("50,"));
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["partial"], false);
    assert_eq!(summary["x_star"].as_array().unwrap().len(), 6);
    assert!(summary["f_star"].is_f64());
    let exps = summary["experiments"].as_array().unwrap();
    assert_eq!(exps.len(), 2);
    for e in exps {
        for key in [
            "name",
            "rounds",
            "final_residual",
            "min_residual",
            "bits",
            "wire_bytes",
            "wall_seconds",
        ] {
            assert!(!e[key].is_null(), "missing {key}");
        }
        assert_eq!(e["rounds"], 50);
    }
    assert!(out.join("config.toml").exists());
}

#[test]
fn the_same_seed_gives_byte_identical_traces() {
    let s = Scratch::new("det");
    let cfg = s.write("small.toml", SMALL);
    let run = |dir: &str, seed: &str| {
        let out = s.path().join(dir);
        run_ok(&cfg, &out, &["--engine", "in-process", "--seed", seed]);
        crate::support::convergence(&out, "cp")
    };
    let (a, b, c) = (run("a", "3"), run("b", "3"), run("c", "4"));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn check_accepts_the_paper_config_and_rejects_a_bad_one_with_exit_2() {
    let paper = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/paper.toml");
    let o = run_cpsgd(&["check", paper]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 agents"));
    let s = Scratch::new("bad");
    let bad = s.write(
        "bad.toml",
        &SMALL.replace("eta = 0.05\nalpha_x", "eta = -0.05\nalpha_x"),
    );
    let o = run_cpsgd(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("experiment[0].eta"), "{}", stderr(&o));
}

#[test]
fn a_diverging_experiment_fails_the_run_but_keeps_the_others() {
    let s = Scratch::new("div");
    let text = SMALL.replace("eta = 0.05\nalpha_x", "eta = 80.0\nalpha_x");
    let cfg = s.write("div.toml", &text);
    let out = s.path().join("out");
    let o = run_cfg(&cfg, &out, &["--engine", "in-process"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("cp") && err.contains("diverged") && err.contains("agent"),
        "{err}"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["experiments"][0]["status"], "diverged");
    assert_eq!(summary["experiments"][1]["status"], "ok");
    let kept = std::fs::read_to_string(out.join("cp/trace.csv")).unwrap();
    assert!(
        kept.lines().count() >= 2,
        "the trace up to divergence is kept"
    );
}
