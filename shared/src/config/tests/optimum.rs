use super::*;

#[test]
fn optimum_keys_are_resolved_and_survive_a_toml_round_trip() {
    let with = |keys: &str| {
        BASE.replace(
            "kind = \"logistic-nonconvex\"",
            &format!("kind = \"logistic-nonconvex\"\n{keys}"),
        )
    };
    let plan = Plan::resolve(Config::parse(BASE).unwrap()).unwrap();
    assert_eq!(plan.problem.optimum.tolerance, DEFAULT_TOLERANCE);
    assert_eq!(plan.problem.optimum.starts, None);
    assert_eq!(plan.problem.optimum.given, None);
    for keys in [
        "optimum = { tolerance = 1e-8, starts = 5 }",
        "optimum.tolerance = 1e-8\noptimum.starts = 5",
    ] {
        let c = Config::parse(&with(keys)).unwrap();
        let again = Config::parse(&c.to_toml()).unwrap();
        assert_eq!(again, c, "{keys}");
        let o = Plan::resolve(again).unwrap().problem.optimum;
        assert_eq!((o.tolerance, o.starts), (1e-8, Some(5)), "{keys}");
    }
    let dir = std::env::temp_dir().join(format!("cpsgd-x-star-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let x = dir.join("x.csv");
    std::fs::write(&x, "0.5,-1,2,0,0,0,0,0,0,1e-3\n").unwrap();
    let keys = format!("dim = 10\nx_star_file = {:?}", x.to_string_lossy());
    let mut c = Config::parse(&with(&keys)).unwrap();
    c.absolutize_paths(&dir);
    let given = Plan::resolve(c).unwrap().problem.optimum.given.unwrap();
    assert_eq!(given.x_star[..3], [0.5, -1.0, 2.0]);
    assert_eq!(given.path, x.to_string_lossy());
    let keys = format!("dim = 9\nx_star_file = {:?}", x.to_string_lossy());
    let e = err_of(&with(&keys));
    assert!(e.contains("x.csv:1: 10 numbers, problem.dim is 9"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(err_of(&with("optimum = { starts = 1001 }")).starts_with("problem.optimum.starts:"));
    assert!(err_of(&with("optimum = { tolerance = 0 }")).starts_with("problem.optimum.tolerance:"));
}

#[test]
fn the_open_ended_search_keys_are_resolved_and_checked() {
    let with = |keys: &str| {
        BASE.replace(
            "kind = \"logistic-nonconvex\"",
            &format!("kind = \"logistic-nonconvex\"\n{keys}"),
        )
    };
    let o = Plan::resolve(Config::parse(BASE).unwrap())
        .unwrap()
        .problem
        .optimum;
    assert_eq!(
        (o.patience, o.time_budget_s),
        (
            crate::problem::DEFAULT_PATIENCE,
            crate::problem::DEFAULT_TIME_BUDGET_S
        )
    );
    let c = Config::parse(&with("optimum = { patience = 7, time_budget_s = 2.5 }")).unwrap();
    let again = Config::parse(&c.to_toml()).unwrap();
    assert_eq!(again, c);
    let o = Plan::resolve(again).unwrap().problem.optimum;
    assert_eq!((o.patience, o.time_budget_s, o.starts), (7, 2.5, None));
    let rule = o.rule();
    assert_eq!(rule.budget, std::time::Duration::from_millis(2500));
    let both = err_of(&with("optimum = { starts = 5, patience = 7 }"));
    assert!(
        both.starts_with("problem.optimum.patience: not used with problem.optimum.starts"),
        "{both}"
    );
    assert!(err_of(&with("optimum = { patience = 0 }")).starts_with("problem.optimum.patience:"));
    assert!(
        err_of(&with("optimum = { time_budget_s = -1 }"))
            .starts_with("problem.optimum.time_budget_s:")
    );
    assert!(
        err_of(&with("optimum = { time_budget_s = 1e300 }"))
            .starts_with("problem.optimum.time_budget_s:")
    );
}
