//! The classifiers across the tool: a synthetic mlp and softmax regression
//! with held-out test samples give the same convergence columns
//! (train_loss, test_loss, test_accuracy among them) in processes and in
//! process, with every algorithm, a Dirichlet split and a modelled link;
//! over seeds, in a sweep, on a graph that changes and across hosts.

use crate::support::{
    Scratch, assert_clean, convergence, run_cpsgd, run_ok as run, stderr, summary,
};
use serde_json::Value;
use std::path::Path;

/// Every algorithm that runs on a fixed graph, Top-4 where it compresses.
const EVERY_ALGORITHM: &str = "\
[[experiment]]\nname = \"cp-top4\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 4 }\ngamma = 1.0\nomega = 0.5\neta = 0.2\nalpha_x = 0.2\n\
[[experiment]]\nname = \"dsgd\"\nalgorithm = \"dsgd\"\neta = 0.2\n\
[[experiment]]\nname = \"lead\"\nalgorithm = \"lead\"\ncompressor = { kind = \"top-k\", k = 4 }\neta = 0.2\ngamma = 1.0\nalpha = 0.05\n\
[[experiment]]\nname = \"beer\"\nalgorithm = \"beer\"\ncompressor = { kind = \"top-k\", k = 4 }\neta = 0.2\ngamma = 0.3\n\
[[experiment]]\nname = \"c-gt\"\nalgorithm = \"c-gt\"\ncompressor = { kind = \"top-k\", k = 4 }\neta = 0.2\ngamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2\n\
[[experiment]]\nname = \"sparq\"\nalgorithm = \"sparq-sgd\"\ncompressor = { kind = \"top-k\", k = 4 }\neta = 0.2\ngamma = 0.5\nsync_every = 2\ntrigger = 0.05\n";

const NAMES: [&str; 6] = ["cp-top4", "dsgd", "lead", "beer", "c-gt", "sparq"];

/// The algorithms that follow a graph that changes.
const CHANGING: &str = "\
[[experiment]]\nname = \"cp-top4\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 4 }\ngamma = 1.0\nomega = 0.5\neta = 0.2\nalpha_x = 0.2\n\
[[experiment]]\nname = \"dsgd\"\nalgorithm = \"dsgd\"\neta = 0.2\n\
[[experiment]]\nname = \"choco\"\nalgorithm = \"choco-sgd\"\ncompressor = { kind = \"top-k\", k = 4 }\ngamma = 0.2\neta = 0.2\n";

// 10 Mbit/s and 2 ms
const NETWORK: &str = "[network]\nlatency_us = 2000\nbandwidth_mbps = 10\n";

/// A synthetic classifier of `kind` (`extra`: its own keys) on `graph`,
/// a fifth of every agent's samples held out for testing, `experiments`.
fn classifier(kind: &str, extra: &str, graph: &str, experiments: &str) -> String {
    format!(
        "rounds = 30\nseed = 5\n[problem]\nkind = \"{kind}\"\n{extra}\nclasses = 3\ndim = 4\nsamples_per_agent = 40\ntest_fraction = 0.2\n\
         [graph]\n{graph}\n[report]\ntarget = {{ test_accuracy = 0.5 }}\n{experiments}"
    )
}

/// The mlp's own keys: one hidden layer of 5, a Dirichlet split.
const MLP: &str = "hidden = [5]\nsplit = { dirichlet = 0.5 }";

/// [`classifier`] of the mlp.
fn mlp(graph: &str, experiments: &str) -> String {
    classifier("mlp", MLP, graph, experiments)
}

/// The trace's `column`, as numbers.
fn column(out: &Path, experiment: &str, column: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(out.join(experiment).join("trace.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == column).unwrap();
    lines
        .map(|l| l.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

/// `names`' convergence columns are the same in `a` and `b`, and whole.
fn assert_same_convergence(a: &Path, b: &Path, names: &[&str]) {
    for name in names {
        let ta = convergence(a, name);
        assert!(ta.lines().count() > 30, "{name}: short trace");
        assert!(
            ta == convergence(b, name),
            "{name}: {} and {} differ",
            a.display(),
            b.display()
        );
    }
}

/// The summary's experiment `name`.
fn experiment(out: &Path, name: &str) -> Value {
    summary(out)["experiments"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == name)
        .unwrap_or_else(|| panic!("{name} in {}", out.display()))
        .clone()
}

#[test]
fn classifiers_give_the_same_convergence_columns_on_both_engines() {
    let s = Scratch::new("learning");
    for (kind, extra, has_x_star) in [("mlp", MLP, false), ("softmax", "lambda = 0.01", true)] {
        let cfg = classifier(kind, extra, "kind = \"paper\"", EVERY_ALGORITHM);
        let plain = s.write(&format!("{kind}.toml"), &cfg);
        let linked = s.write(&format!("{kind}-net.toml"), &format!("{cfg}{NETWORK}"));
        let (p, i, l) = (
            s.path().join(format!("{kind}-p")),
            s.path().join(format!("{kind}-i")),
            s.path().join(format!("{kind}-l")),
        );
        // a modelled link gates the rounds of processes, never their math
        run(&linked, &p, &["--engine", "processes"]);
        run(&plain, &i, &["--engine", "in-process"]);
        run(&linked, &l, &["--engine", "in-process"]);
        assert_same_convergence(&p, &i, &NAMES);
        assert_same_convergence(&l, &i, &NAMES);
        for name in NAMES {
            let accuracy = column(&i, name, "test_accuracy");
            assert!(
                accuracy.iter().all(|a| (0.0..=1.0).contains(a)),
                "{kind} {name}: {accuracy:?}"
            );
            let loss = column(&i, name, "train_loss");
            assert!(loss.last() < loss.first(), "{kind} {name}: {loss:?}");
            let residual = column(&i, name, "residual");
            assert_eq!(residual.iter().all(|r| r.is_nan()), !has_x_star, "{kind}");
            // the target is the test accuracy's, in rounds and in time
            let (ep, el) = (experiment(&p, name), experiment(&l, name));
            let reached = accuracy.iter().position(|a| *a >= 0.5).map(|k| k as u64);
            assert_eq!(ep["rounds_to_target"].as_u64(), reached, "{kind} {name}");
            assert_eq!(el["rounds_to_target"], ep["rounds_to_target"]);
            assert_eq!(
                el["seconds_to_target"].is_number(),
                reached.is_some(),
                "{kind} {name}: {el}"
            );
            assert!(ep["test_accuracy"].as_f64().is_some(), "{kind}: {ep}");
        }
        assert_clean(&p);
    }
}

#[test]
fn a_classifier_over_seeds_is_each_seed_run_alone() {
    let s = Scratch::new("learning-seeds");
    let cfg = s.write("mlp.toml", &mlp("kind = \"paper\"", EVERY_ALGORITHM));
    let (seeds, alone) = (s.path().join("seeds"), s.path().join("seed6"));
    run(&cfg, &seeds, &["--engine", "in-process", "--seeds", "2"]);
    run(&cfg, &alone, &["--engine", "in-process", "--seed", "6"]);
    for name in NAMES {
        let mine = convergence(&seeds.join(name), "seed-6");
        assert_eq!(mine, convergence(&alone, name), "{name}");
        // the seed changes the data and its split
        assert_ne!(mine, convergence(&seeds.join(name), "seed-5"), "{name}");
        let (e, one) = (experiment(&seeds, name), experiment(&alone, name));
        assert_eq!(e["seeds"][1]["seed"], 6);
        for key in ["rounds_to_target", "test_accuracy"] {
            assert_eq!(e["seeds"][1][key], one[key], "{name}: {key}");
        }
        let spread = &e["stats"]["test_accuracy"];
        assert_eq!(spread["n"], 2, "{name}: {spread}");
    }
}

#[test]
fn a_sweep_over_splits_runs_each_split_as_its_own_run() {
    let s = Scratch::new("learning-sweep");
    let base = classifier(
        "softmax",
        "split = \"iid\"",
        "kind = \"ring\"\nagents = 4",
        EVERY_ALGORITHM,
    );
    s.write("base.toml", &base);
    let splits = ["\"iid\"", "\"by-label\"", "{ dirichlet = 0.3 }"];
    let file = s.write(
        "sweep.toml",
        &format!(
            "base = \"base.toml\"\n[sweep]\nexperiments = [\"cp-top4\", \"beer\"]\n[grid]\n\"problem.split\" = [{}]\n",
            splits.join(", ")
        ),
    );
    let out = s.path().join("out");
    let o = run_cpsgd(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "in-process",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut points: Vec<_> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    points.sort();
    assert_eq!(points.len(), 3, "{points:?}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let at = |c: &str| header.iter().position(|h| *h == c).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 6, "3 points x 2 experiments:\n{csv}");
    for (k, (point, split)) in points.iter().zip(splits).enumerate() {
        let alone = s.path().join(format!("alone-{k}"));
        let cfg = s.write(
            &format!("alone-{k}.toml"),
            &base.replace("split = \"iid\"", &format!("split = {split}")),
        );
        run(&cfg, &alone, &["--engine", "in-process"]);
        assert_same_convergence(point, &alone, &["cp-top4", "beer"]);
        for (j, name) in ["cp-top4", "beer"].iter().enumerate() {
            let row = &rows[2 * k + j];
            assert_eq!(row[at("experiment")], *name);
            assert_eq!(row[at("status")], "ok", "{row:?}");
            let e = experiment(&alone, name);
            let cell = row[at("test_accuracy")].parse::<f64>().unwrap();
            assert_eq!(Some(cell), e["test_accuracy"].as_f64(), "{row:?}");
            let reached = e["rounds_to_target"].as_u64().map(|r| r.to_string());
            assert_eq!(
                row[at("rounds_to_target")],
                reached.as_deref().unwrap_or(""),
                "{row:?}"
            );
        }
    }
    // the splits deal the same samples out differently
    let traces: Vec<String> = points.iter().map(|p| convergence(p, "cp-top4")).collect();
    assert!(traces[0] != traces[1] && traces[1] != traces[2] && traces[0] != traces[2]);
}

#[test]
fn a_classifier_on_a_changing_graph_is_the_same_in_both_engines() {
    let s = Scratch::new("learning-dynamics");
    let graph = "kind = \"ring\"\nagents = 5\ntime_varying = { edge_probability = 0.6 }";
    let outage = "[[dynamics.link_down]]\nbetween = [1, 2]\nrounds = [5, 15]\n";
    let cfg = s.write("ring.toml", &format!("{}{outage}", mlp(graph, CHANGING)));
    let (p, i) = (s.path().join("p"), s.path().join("i"));
    run(&cfg, &p, &["--engine", "processes"]);
    run(&cfg, &i, &["--engine", "in-process"]);
    assert_same_convergence(&p, &i, &["cp-top4", "dsgd", "choco"]);
    let edges = column(&i, "dsgd", "active_edges");
    assert!(edges.iter().any(|e| *e < 5.0), "{edges:?}");
    assert_clean(&p);
}

#[test]
fn a_classifier_across_hosts_matches_the_in_process_engine() {
    let Some(net) = crate::netns::TestNet::new("learning", 2) else {
        return;
    };
    let s = Scratch::new("learning-hosts");
    let cfg = s.write("mlp.toml", &mlp("kind = \"paper\"", EVERY_ALGORITHM));
    let reference = crate::support::in_process_reference(&s, &cfg, &[]);
    // each host gets its agents' shares; the test samples stay with the
    // orchestrator, which scores x̄
    let hosts = s.write(
        "hosts.toml",
        &crate::hosts::hosts_file(&net, &[&[0, 1, 2], &[3, 4, 5]], false),
    );
    let out = s.path().join("auto");
    let o = crate::hosts::run_in(&net, &cfg, &hosts, &out, &["--transport", "auto"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_convergence(&out, &reference, &NAMES);
    assert_clean(&out);
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}
