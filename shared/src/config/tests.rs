use super::*;

fn err_of(text: &str) -> String {
    match Config::parse(text).and_then(Plan::resolve) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const BASE: &str = r#"
rounds = 10
seed = 1
[problem]
kind = "logistic-nonconvex"
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "a"
algorithm = "dsgd"
eta = 0.1
"#;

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
    let t = &plan.experiments[4].params;
    assert_eq!(
        t.gamma.unwrap(),
        Schedule {
            scale: 45.0,
            power: 1.0
        }
    );
    assert_eq!(
        t.eta,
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
        ("kind = \"ring\"", "kind = \"hypercube\"", "graph.kind"),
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
fn a_disconnected_graph_is_rejected_with_its_components() {
    let dir = std::env::temp_dir().join(format!("cpsgd-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("g.txt");
    std::fs::write(&f, "0 1\n2 3\n").unwrap();
    let text = BASE.replace(
        "kind = \"ring\"",
        &format!("kind = \"edges\"\nfile = {:?}", f.to_string_lossy()),
    );
    let e = err_of(&text);
    assert!(
        e.contains("disconnected") && e.contains("{0,1}, {2,3}"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn data_files_are_loaded_and_checked() {
    let dir = std::env::temp_dir().join(format!("cpsgd-data-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = Vec::new();
    for i in 0..4 {
        let f = dir.join(format!("a{i}.svm"));
        std::fs::write(&f, format!("+1 1:{i} 3:1\n-1 2:0.5 3:2\n0 1:1\n")).unwrap();
        files.push(f.to_string_lossy().into_owned());
    }
    let with_files = |files: &[String]| {
        BASE.replace(
            "kind = \"logistic-nonconvex\"",
            &format!("kind = \"logistic-nonconvex\"\ndata_files = {files:?}"),
        )
    };
    let plan = Plan::resolve(Config::parse(&with_files(&files)).unwrap()).unwrap();
    assert_eq!(plan.problem.dim, 3);
    assert_eq!(plan.local_problem(1).targets, vec![1.0, -1.0, -1.0]);
    // one file too few
    assert!(err_of(&with_files(&files[..3])).contains("problem.data_files"));
    // a file with another dimension
    std::fs::write(&files[2], "+1 1:1 4:1\n").unwrap();
    assert!(err_of(&with_files(&files)).contains("a2.svm"));
    // a missing file
    let mut missing = files.clone();
    missing[1] = dir.join("nope.svm").to_string_lossy().into_owned();
    assert!(err_of(&with_files(&missing)).contains("nope.svm"));
    std::fs::remove_dir_all(&dir).unwrap();
}
