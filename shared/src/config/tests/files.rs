use super::*;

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
    // an agent's plan holds its own share only, and reads no file
    let x0 = dir.join("x0.csv");
    std::fs::write(&x0, "0.5,1,2\n3,4,5\n-0.25,0,1e-3\n6,7,8\n").unwrap();
    let text = with_files(&files).replace(
        "[graph]",
        &format!("x0_file = {:?}\n\n[graph]", x0.to_string_lossy()),
    );
    let full = Plan::resolve(Config::parse(&text).unwrap()).unwrap();
    let shares: Vec<_> = (0..4).map(|i| full.agent_share(i)).collect();
    std::fs::remove_file(&x0).unwrap();
    for f in &files {
        std::fs::rename(f, format!("{f}.gone")).unwrap();
    }
    for (i, share) in shares.iter().enumerate() {
        let own = Plan::resolve_agent(share.config.clone(), i, share.inputs()).unwrap();
        assert_eq!(own.local_problem(i), full.local_problem(i));
        assert_eq!(own.initial_point(i), full.initial_point(i));
        assert!(matches!(own.problem.data, DataSource::Own { agent, .. } if agent == i));
    }
    let e = Plan::resolve_agent(shares[1].config.clone(), 1, Default::default()).unwrap_err();
    assert!(e.to_string().contains("problem.data_files"), "{e}");
    let e = Plan::resolve_agent(shares[1].config.clone(), 9, shares[1].inputs()).unwrap_err();
    assert!(e.to_string().contains("only 4 agents"), "{e}");
    for f in &files {
        std::fs::rename(format!("{f}.gone"), f).unwrap();
    }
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

#[test]
fn a_logistic_problem_with_more_dimensions_than_samples_is_warned_of() {
    let plan_of = |problem: &str| {
        let text = BASE.replace("kind = \"logistic-nonconvex\"\n", problem);
        Plan::resolve(Config::parse(&text).unwrap()).unwrap()
    };
    let wide = plan_of("kind = \"logistic-nonconvex\"\ndim = 800\nsamples_per_agent = 200\n");
    let w = wide.optimum_warning().expect("d = 800 = 4 · 200 samples");
    assert!(
        w.contains("problem.dim = 800") && w.contains("800 samples"),
        "{w}"
    );
    let tall = plan_of("kind = \"logistic-nonconvex\"\ndim = 799\nsamples_per_agent = 200\n");
    assert_eq!(tall.optimum_warning(), None);
    let quadratic = plan_of("kind = \"quadratic\"\ndim = 800\n");
    assert_eq!(quadratic.optimum_warning(), None);
    assert_eq!(
        Plan::resolve(Config::paper()).unwrap().optimum_warning(),
        None
    );
}

/// LIBSVM text of the shape of scikit-learn's digits (64 features, 10
/// classes, labels 0..9), a stand-in for the files the digits recipe of
/// docs/guide/classifiers.md writes beside configs/digits.toml.
fn digits_stand_in() -> String {
    let (x, y) = crate::problem::synthetic_classes(10, 64, 1400, 1);
    crate::problem::write_libsvm(&x, &y, 64)
}

/// The folder a shipped config's data files are read from: configs/ when
/// they are there, else `stand_ins`, filled with stand-ins for them.
fn data_folder(
    c: &Config,
    configs: &std::path::Path,
    stand_ins: &std::path::Path,
) -> std::path::PathBuf {
    let files: Vec<&String> = [&c.problem.data_file, &c.problem.test_file]
        .into_iter()
        .flatten()
        .collect();
    if files.iter().all(|f| configs.join(f).is_file()) {
        return configs.to_path_buf();
    }
    std::fs::create_dir_all(stand_ins).unwrap();
    for f in files {
        std::fs::write(stand_ins.join(f), digits_stand_in()).unwrap();
    }
    stand_ins.to_path_buf()
}

#[test]
fn every_shipped_config_resolves() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let stand_ins = std::env::temp_dir().join(format!("cpsgd-configs-{}", std::process::id()));
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // sweep files are grids over a config, read by the orchestrator
        if !name.ends_with(".toml") || name.starts_with("sweep-") {
            continue;
        }
        let mut c = Config::parse(&std::fs::read_to_string(&path).unwrap())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let data = data_folder(&c, &dir, &stand_ins);
        c.absolutize_paths(&data);
        Plan::resolve(c).unwrap_or_else(|e| panic!("{name}: {e}"));
        seen += 1;
    }
    let _ = std::fs::remove_dir_all(&stand_ins);
    assert!(seen >= 7, "{seen} configs");
}
