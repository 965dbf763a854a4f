//! The in-process engine against the numpy reference of CP-SGD
//! (`numpy/cpsgd_reference.py`, written from the paper's equations): with
//! exact gradients and deterministic compressors both compute the same
//! trajectory, so every metric of every round agrees to rounding.
//!
//! Runs on `$CPSGD_PYTHON`, else on a venv with `numpy/requirements.txt`
//! that it makes under the target directory on first use; when neither
//! can be had the test fails and says why.

mod support;

use benches::reference::ReferenceRow;
use shared::config::{Config, Plan};
use shared::metrics::TraceRow;
use support::{TempDir, each_experiment, paper, python, worst};

/// The paper's problem and graph with exact gradients: the F row with
/// Top-2 and with no compression, and the tuned time-varying row.
fn config(wire: &str) -> String {
    let experiments = r#"
[[experiment]]
name = "F-top2"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2

[[experiment]]
name = "F-identity"
algorithm = "cp-sgd"
compressor = { kind = "identity" }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2

[[experiment]]
name = "T-tuned-top3"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 3 }
gamma = { scale = 2.0, power = 0.25 }
omega = { scale = 0.25, power = 0.25 }
eta = { scale = 0.1, power = -0.25 }
alpha_x = 0.2
"#;
    paper(400, wire, experiments)
}

/// Largest relative difference allowed in any metric of any round.
const TOLERANCE: f64 = 1e-10;

type Column = fn(&TraceRow, &ReferenceRow, f64) -> (f64, f64);

fn check(wire: &str) {
    each_experiment(&config(wire), wire, &[], |inst, name, pairs| {
        assert_eq!(pairs.len(), 401, "{name}: rows");
        // f(x̄) rather than f(x̄) − f*: the difference cancels digits
        let f_star = inst.optimum.f_star;
        let columns: [(&str, Column); 4] = [
            ("residual", |r, p, _| (r.residual, p.residual)),
            ("consensus_error", |r, p, _| {
                (r.consensus_error, p.consensus_error)
            }),
            ("grad_norm_sq", |r, p, _| (r.grad_norm_sq, p.grad_norm_sq)),
            ("f(xbar)", |r, p, f| {
                (r.suboptimality + f, p.suboptimality + f)
            }),
        ];
        for (column, col) in columns {
            let (rel, round) = worst(pairs, |r, p| col(r, p, f_star));
            eprintln!("{wire} {name}: {column} max relative difference {rel:.2e} (round {round})");
            assert!(
                rel <= TOLERANCE,
                "{wire} {name}: {column} differs from numpy by {rel:.2e} (relative) in round {round}, more than {TOLERANCE:e}"
            );
        }
    });
}

#[test]
fn engine_matches_numpy_with_f32_wire() {
    check("f32");
}

#[test]
fn engine_matches_numpy_with_f64_wire() {
    check("f64");
}

/// A classifier's loss and gradient equal the numpy reference's
/// (`numpy/classifier_reference.py`, from the definition): softmax
/// regression and a two-layer tanh network, with and without the
/// regularizer, at a keyed random point.
#[test]
fn classifier_gradients_match_numpy() {
    use benches::reference::classifier_reference;
    let python = python();
    let dir = TempDir::new("classifier");
    for (problem, lambda) in [
        ("kind = \"softmax\"", 0.0),
        ("kind = \"softmax\"", 0.01),
        ("kind = \"mlp\"\nhidden = [7, 5]", 0.0),
        ("kind = \"mlp\"\nhidden = [7, 5]", 0.3),
    ] {
        let config = Config::parse(&format!(
            "rounds = 1\nseed = 1\n[graph]\nkind = \"paper\"\n[problem]\n{problem}\nlambda = {lambda}\n\
             classes = 4\ndim = 6\nsamples_per_agent = 37\n\
             [[experiment]]\nname = \"d\"\nalgorithm = \"dsgd\"\neta = 0.1\n"
        ))
        .unwrap();
        let plan = Plan::resolve(config).unwrap();
        let p = plan.local_problem(2);
        let x: Vec<f64> = (0..p.dim).map(|i| 0.7 * (i as f64 * 1.3).sin()).collect();
        let mut g = vec![0.0; p.dim];
        let v = p.value_and_gradient(&x, &mut g);
        let doc = classifier_reference(&python, &p, &x, &dir.0, &["gradient"])
            .unwrap_or_else(|e| panic!("{e}"));
        let want_v = doc["value"].as_f64().unwrap();
        let want_g: Vec<f64> = doc["gradient"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_f64().unwrap())
            .collect();
        assert_eq!(want_g.len(), p.dim, "{problem}");
        assert!(
            (v - want_v).abs() <= 1e-12 * (1.0 + want_v.abs()),
            "{problem} λ={lambda}: {v} vs {want_v}"
        );
        for (s, (a, b)) in g.iter().zip(&want_g).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{problem} λ={lambda} s={s}: {a} vs {b}"
            );
        }
    }
}
