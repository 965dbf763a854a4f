use super::*;

#[test]
fn the_embedded_config_is_the_paper_table() {
    let plan = Plan::resolve(Config::paper()).unwrap();
    assert_eq!(plan.rounds(), 2000);
    assert_eq!(plan.agents(), 6);
    assert_eq!(plan.problem.dim, 10);
    let names: Vec<_> = plan.experiments.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "DSGD",
            "Choco-SGD-C1",
            "CP-SGD-F-C1",
            "CP-SGD-F-C2",
            "CP-SGD-T-C1",
            "CP-SGD-T-C1-tuned"
        ]
    );
    let crate::algorithm::Algorithm::CpSgd { eta, gamma, .. } =
        plan.experiments[4].params.algorithm
    else {
        panic!("{:?}", plan.experiments[4]);
    };
    assert_eq!(
        gamma,
        Schedule {
            scale: 45.0,
            power: 1.0
        }
    );
    assert_eq!(
        eta,
        Schedule {
            scale: 1e-4,
            power: -1.0
        }
    );
}

#[test]
fn a_config_survives_a_toml_round_trip() {
    let c = Config::paper();
    assert_eq!(Config::parse(&c.to_toml()).unwrap(), c);
}

#[test]
fn defaults_follow_the_paper() {
    let plan = Plan::resolve(Config::parse(BASE).unwrap()).unwrap();
    assert_eq!(plan.problem.dim, 10);
    assert_eq!(plan.problem.lambda, 0.001);
    assert_eq!(plan.problem.alpha, 1.0);
    assert_eq!(plan.local_problem(0).samples(), 200);
    let x0 = plan.initial_point(2);
    assert!(x0.iter().all(|v| (0.0..1.0).contains(v)));
}

#[test]
fn errors_name_the_key() {
    let cases: &[(&str, &str, &str)] = &[
        ("rounds = 10", "rounds = 0", "rounds"),
        ("eta = 0.1", "eta = -0.1", "experiment[0].eta"),
        ("eta = 0.1", "eta = 0.0", "experiment[0].eta"),
        ("eta = 0.1", "eta = nan", "experiment[0].eta"),
        ("eta = 0.1", "eta = 0.1\ngamma = 1.0", "experiment[0].gamma"),
        (
            "algorithm = \"dsgd\"",
            "algorithm = \"adam\"",
            "experiment[0].algorithm",
        ),
        ("agents = 4", "agents = 1", "graph.agents"),
        ("kind = \"ring\"", "kind = \"hypertorus\"", "graph.kind"),
        (
            "kind = \"logistic-nonconvex\"",
            "kind = \"svm\"",
            "problem.kind",
        ),
        (
            "eta = 0.1",
            "eta = 0.1\ncompressor = { kind = \"top-k\", k = 0 }",
            "experiment[0].compressor",
        ),
        (
            "eta = 0.1",
            "eta = 0.1\ncompressor = { kind = \"top-k\", k = 11 }",
            "experiment[0].compressor",
        ),
        (
            "eta = 0.1",
            "eta = 0.1\ncompressor = { kind = \"b-bit\", bits = 17 }",
            "experiment[0].compressor",
        ),
        (
            "eta = 0.1",
            "eta = { scale = 0.1, power = -1.0, offset = 2 }",
            "eta",
        ),
        ("seed = 1", "seed = 1\nwire_float = \"f16\"", "wire_float"),
        ("seed = 1", "seed = 1\nspeed = 3", "speed"),
    ];
    for (from, to, key) in cases {
        let text = BASE.replacen(from, to, 1);
        let e = err_of(&text);
        assert!(e.contains(key), "{to:?}: {e:?} does not name {key}");
    }
}

#[test]
fn integer_step_sizes_are_numbers() {
    let plan =
        Plan::resolve(Config::parse(&BASE.replace("eta = 0.1", "eta = 1")).unwrap()).unwrap();
    assert_eq!(
        plan.experiments[0].params.algorithm.eta(),
        Schedule::constant(1.0)
    );
}

#[test]
fn a_relative_target_is_a_fraction_of_r0_and_its_errors_name_the_key() {
    let base = PAPER_CONFIG.replace(
        "target_residual = 1.0",
        "target_residual = { relative = 0.01 }",
    );
    assert_ne!(base, PAPER_CONFIG, "the paper config sets the target");
    let c = Config::parse(&base).unwrap();
    assert_eq!(
        c.report.target_residual,
        Target::Relative { relative: 0.01 }
    );
    assert_eq!(c.report.target_residual.resolve(300.0), 3.0);
    assert_eq!(Target::Absolute(0.5).resolve(300.0), 0.5);
    for (bad, key) in [
        ("{ relative = -1.0 }", "report.target_residual.relative"),
        ("{ relative = 0.0 }", "report.target_residual.relative"),
        ("{ fraction = 0.1 }", "report.target_residual"),
        ("\"small\"", "report.target_residual"),
    ] {
        let text =
            PAPER_CONFIG.replace("target_residual = 1.0", &format!("target_residual = {bad}"));
        let err = err_of(&text);
        assert!(err.contains(key), "{bad}: {err}");
    }
}
