use super::*;

#[test]
fn bad_triggers_name_their_key() {
    let choco = "algorithm = \"choco-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 0.5";
    for (algorithm, trigger, want) in [
        ("algorithm = \"dsgd\"", "1e-3", "not a parameter of dsgd"),
        (choco, "-1e-3", "non-negative"),
        (choco, "{ scale = 1e-3, power = nan }", "power"),
        (choco, "{ scale = 1e-3, offset = 1 }", "offset"),
    ] {
        let text = BASE
            .replacen("algorithm = \"dsgd\"", algorithm, 1)
            .replacen("eta = 0.1", &format!("eta = 0.1\ntrigger = {trigger}"), 1);
        let e = err_of(&text);
        assert!(
            e.contains("experiment[0].trigger") && e.contains(want),
            "{e}"
        );
    }
}

#[test]
fn each_algorithm_takes_its_own_keys_only() {
    let top2 = "compressor = { kind = \"top-k\", k = 2 }";
    let with = |algorithm: &str, keys: &str| {
        BASE.replacen(
            "algorithm = \"dsgd\"",
            &format!("algorithm = \"{algorithm}\"\n{top2}"),
            1,
        )
        .replacen("eta = 0.1", &format!("eta = 0.1\n{keys}"), 1)
    };
    let good = [
        ("lead", "gamma = 1\nalpha = 0.05"),
        ("beer", "gamma = 0.3"),
        (
            "c-gt",
            "gamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2",
        ),
        ("sparq-sgd", "gamma = 0.5\nsync_every = 2\ntrigger = 0.05"),
    ];
    for (algorithm, keys) in good {
        let plan = Plan::resolve(Config::parse(&with(algorithm, keys)).unwrap()).unwrap();
        assert_eq!(plan.experiments[0].kind().name(), algorithm);
    }
    let bad = [
        (
            "lead",
            "gamma = 1\nalpha = 0.05\nomega = 1",
            "experiment[0].omega",
            "not a parameter of lead",
        ),
        (
            "lead",
            "gamma = 1",
            "experiment[0].alpha",
            "required by lead",
        ),
        (
            "lead",
            "gamma = 1\nalpha = 2",
            "experiment[0].alpha",
            "(0, 1]",
        ),
        (
            "lead",
            "gamma = 1\nalpha = 0.05\ntrigger = 0.1",
            "experiment[0].trigger",
            "not a parameter of lead",
        ),
        (
            "beer",
            "gamma = 0.3\ntrigger = 0.1",
            "experiment[0].trigger",
            "sparq-sgd",
        ),
        (
            "beer",
            "gamma = 0.3\nsync_every = 2",
            "experiment[0].sync_every",
            "not a parameter of beer",
        ),
        (
            "c-gt",
            "gamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2",
            "experiment[0].alpha_y",
            "required by c-gt",
        ),
        (
            "c-gt",
            "gamma = 0.8\ngamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2",
            "experiment[0].gamma",
            "not a parameter of c-gt",
        ),
        (
            "sparq-sgd",
            "gamma = 0.5\nsync_every = 0",
            "experiment[0].sync_every",
            "at least 1",
        ),
        (
            "sparq-sgd",
            "gamma = 0.5",
            "experiment[0].sync_every",
            "required by sparq-sgd",
        ),
        (
            "choco-sgd",
            "gamma = 0.5\nalpha = 0.1",
            "experiment[0].alpha",
            "not a parameter of choco-sgd",
        ),
    ];
    for (algorithm, keys, key, want) in bad {
        let e = err_of(&with(algorithm, keys));
        assert!(
            e.starts_with(key) && e.contains(want),
            "{algorithm} {keys:?}: {e}"
        );
    }
    let e = err_of(&with("lead", "gamma = 1\nalpha = 0.05").replacen(
        "compressor = { kind = \"top-k\", k = 2 }\n",
        "",
        1,
    ));
    assert!(
        e.starts_with("experiment[0].compressor") && e.contains("required by lead"),
        "{e}"
    );
}

#[test]
fn every_method_runs_on_a_changing_graph() {
    // each keeps per-edge copies now: an outage or a graph that varies is
    // accepted with any of them (docs/dynamics.md)
    for (algorithm, keys) in [
        ("lead", "gamma = 1\nalpha = 0.05"),
        ("beer", "gamma = 0.3"),
        (
            "c-gt",
            "gamma_x = 0.8\ngamma_y = 0.8\nalpha_x = 0.2\nalpha_y = 0.2",
        ),
        ("sparq-sgd", "gamma = 0.5\nsync_every = 2\ntrigger = 0.05"),
    ] {
        let exp = BASE.replacen(
            "algorithm = \"dsgd\"",
            &format!(
                "algorithm = \"{algorithm}\"\ncompressor = {{ kind = \"top-k\", k = 2 }}\n{keys}"
            ),
            1,
        );
        let outage = format!("{exp}\n[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [2, 4]\n");
        let varying = exp.replacen(
            "agents = 4",
            "agents = 4\ntime_varying = \"random-matching\"",
            1,
        );
        for text in [outage, varying] {
            let plan = Plan::resolve(Config::parse(&text).unwrap());
            assert!(plan.unwrap().changing_graph().is_some(), "{algorithm}");
        }
    }
}
