//! Grid keys, point ids, CSV and whole-sweep validation.

use super::csv::{csv_field, csv_float};
use super::grid::{GridKey, Seg, apply, parse_key};
use super::plan::{build, point_plan};
use super::point_id::{MAX_ID, choice, point_id, short_names, slug};
use shared::config::Config;
use toml::Value;

fn key(s: &str) -> Vec<Seg> {
    parse_key(s).unwrap_or_else(|e| panic!("{s}: {e}"))
}

fn k(s: &str) -> Seg {
    Seg::Key(s.into())
}

#[test]
fn keys_parse_into_parts() {
    assert_eq!(key("seed"), [k("seed")]);
    assert_eq!(key("graph.agents"), [k("graph"), k("agents")]);
    assert_eq!(
        key("experiment.2.eta"),
        [k("experiment"), Seg::Index(2), k("eta")]
    );
    assert_eq!(
        key("experiment.*.compressor"),
        [k("experiment"), Seg::All, k("compressor")]
    );
    assert_eq!(
        key("experiment[CP-SGD-F-C1].eta"),
        [k("experiment"), Seg::Name("CP-SGD-F-C1".into()), k("eta")]
    );
    assert_eq!(
        key("experiment[a.b].eta"),
        [k("experiment"), Seg::Name("a.b".into()), k("eta")]
    );
    assert_eq!(
        key("experiment[3].eta"),
        [k("experiment"), Seg::Index(3), k("eta")]
    );
    assert_eq!(
        key("experiment[*].eta"),
        [k("experiment"), Seg::All, k("eta")]
    );
    assert_eq!(
        key("experiment.0.eta.scale"),
        [k("experiment"), Seg::Index(0), k("eta"), k("scale")]
    );
    assert_eq!(key("runtime.spin_us"), [k("runtime"), k("spin_us")]);
    for bad in [
        "", ".", "a.", ".a", "a..b", "a[", "a[]", "a b", "a.[0]", "a]b", "a=b",
    ] {
        assert!(parse_key(bad).is_err(), "{bad:?} should not parse");
    }
    assert!(
        parse_key("experiment.99999999999999999999999")
            .unwrap_err()
            .contains("too large")
    );
}

fn tree(text: &str) -> Value {
    Value::Table(toml::from_str(text).unwrap())
}

const BASE: &str = r#"
seed = 1
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "a"
eta = 0.1
[[experiment]]
name = "b"
eta = 0.2
[[experiment]]
name = "c.d"
eta = 0.3
"#;

fn etas(t: &Value) -> Vec<f64> {
    t["experiment"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["eta"].as_float().unwrap())
        .collect()
}

#[test]
fn overrides_land_where_the_key_points() {
    let v = Value::Float(9.0);
    let mut t = tree(BASE);
    let set = apply(&mut t, &key("experiment.1.eta"), &v, None).unwrap();
    assert_eq!(
        set,
        [vec!["experiment".to_string(), "1".into(), "eta".into()]]
    );
    assert_eq!(etas(&t), [0.1, 9.0, 0.3]);

    let mut t = tree(BASE);
    assert_eq!(
        apply(&mut t, &key("experiment.*.eta"), &v, None)
            .unwrap()
            .len(),
        3
    );
    assert_eq!(etas(&t), [9.0, 9.0, 9.0]);

    let mut t = tree(BASE);
    apply(&mut t, &key("experiment[c.d].eta"), &v, None).unwrap();
    assert_eq!(etas(&t), [0.1, 0.2, 9.0]);

    let mut t = tree(BASE);
    apply(&mut t, &key("graph.agents"), &Value::Integer(12), None).unwrap();
    apply(&mut t, &key("seed"), &Value::Integer(3), None).unwrap();
    assert_eq!(t["graph"]["agents"].as_integer(), Some(12));
    assert_eq!(t["seed"].as_integer(), Some(3));

    // a key the base lacks is added (the config parser judges it)
    let mut t = tree(BASE);
    apply(&mut t, &key("experiment.0.gamma"), &v, None).unwrap();
    apply(
        &mut t,
        &key("runtime.wait"),
        &Value::String("spin".into()),
        None,
    )
    .unwrap();
    assert_eq!(t["experiment"][0]["gamma"].as_float(), Some(9.0));
    assert_eq!(t["runtime"]["wait"].as_str(), Some("spin"));

    // a table value replaces the whole table
    let mut t = tree("[[experiment]]\nname = \"a\"\ncompressor = { kind = \"top-k\", k = 2 }\n");
    let bbit = tree("kind = \"b-bit\"\nbits = 4\n");
    apply(&mut t, &key("experiment.0.compressor"), &bbit, None).unwrap();
    assert_eq!(t["experiment"][0]["compressor"], bbit);
}

#[test]
fn overrides_that_point_nowhere_say_why() {
    let v = Value::Float(1.0);
    let err = |k: &str| apply(&mut tree(BASE), &key(k), &v, None).unwrap_err();
    let e = err("experiment.3.eta");
    assert!(
        e.contains("no experiment 3") && e.contains("indexes 0 to 2"),
        "{e}"
    );
    let e = err("experiment[zz].eta");
    assert!(e.contains("\"zz\"") && e.contains("a, b, c.d"), "{e}");
    assert!(err("experiment.eta").contains("is a list"));
    assert!(err("graph.0").contains("is a table"));
    assert!(
        err("seed.x").contains("seed is an integer"),
        "{}",
        err("seed.x")
    );
    assert!(err("nothing.0.x").contains("no such list"));
}

#[test]
fn the_keep_list_limits_what_keys_select() {
    let keep = vec!["a".to_string(), "c.d".to_string()];
    let v = Value::Float(9.0);
    let mut t = tree(BASE);
    apply(&mut t, &key("experiment.*.eta"), &v, Some(&keep)).unwrap();
    assert_eq!(etas(&t), [9.0, 0.2, 9.0]);
    let e = apply(&mut tree(BASE), &key("experiment.1.eta"), &v, Some(&keep)).unwrap_err();
    assert!(e.contains("not among the [sweep] experiments"), "{e}");
    let e = apply(&mut tree(BASE), &key("experiment[b].eta"), &v, Some(&keep)).unwrap_err();
    assert!(e.contains("(b)"), "{e}");
    // the keep-list only concerns the experiment list
    apply(&mut tree(BASE), &key("graph.agents"), &v, Some(&keep)).unwrap();
}

fn grid_key(text: &str, values: Vec<Value>) -> GridKey {
    GridKey {
        text: text.into(),
        segs: key(text),
        values,
        short: String::new(),
    }
}

#[test]
fn keys_setting_the_same_place_are_refused() {
    let base = tree(BASE);
    let keys = [
        grid_key("experiment.*.eta", vec![Value::Float(1.0)]),
        grid_key("experiment[b].eta", vec![Value::Float(2.0)]),
    ];
    let (i, m) = build(&base, &keys, &[0, 0], None, 2).unwrap_err();
    assert_eq!(i, 1);
    assert!(
        m.contains("experiment.1.eta") && m.contains("experiment.*.eta"),
        "{m}"
    );
    let keys = [
        grid_key("experiment.0", vec![tree("name = \"a\"")]),
        grid_key("experiment.0.eta", vec![Value::Float(2.0)]),
    ];
    assert!(build(&base, &keys, &[0, 0], None, 2).is_err());
    let keys = [
        grid_key("experiment.0.eta", vec![Value::Float(1.0)]),
        grid_key("experiment.1.eta", vec![Value::Float(2.0)]),
    ];
    let t = build(&base, &keys, &[0, 0], Some(&["a".to_string()]), 2).unwrap_err();
    assert!(t.1.contains("not among"), "{t:?}");
    let t = build(&base, &keys[..1], &[0], Some(&["a".to_string()]), 1).unwrap();
    assert_eq!(etas(&t), [1.0], "the keep-list drops the other experiments");
}

#[test]
fn the_first_key_varies_slowest() {
    let lens = [2, 3];
    let all: Vec<Vec<usize>> = (0..6).map(|p| choice(p, &lens)).collect();
    assert_eq!(all, [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]);
    assert_eq!(choice(0, &[]), Vec::<usize>::new());
}

#[test]
fn point_ids_are_short_safe_and_deterministic() {
    let comp = tree("kind = \"top-k\"\nk = 2\n");
    assert_eq!(slug(&comp), "top-k-k2");
    assert_eq!(
        slug(&tree("scale = 0.1\npower = -0.25\n")),
        "power-0.25-scale0.1"
    );
    assert_eq!(slug(&Value::Float(0.05)), "0.05");
    assert_eq!(slug(&Value::String("ring".into())), "ring");
    let parts = vec![
        ("compressor".to_string(), slug(&comp)),
        ("seed".to_string(), "2".to_string()),
    ];
    assert_eq!(point_id(7, 4, &parts), "0007-compressor=top-k-k2-seed=2");
    assert_eq!(point_id(3, 4, &[]), "0003");
    let odd = vec![("x".to_string(), "a/b c*".to_string())];
    assert_eq!(point_id(1, 4, &odd), "0001-x=a_b_c_");
    let long = vec![("file".to_string(), "y".repeat(300))];
    let id = point_id(12, 4, &long);
    assert_eq!(id.len(), MAX_ID);
    assert!(id.starts_with("0012-file=yyy"));
    assert_eq!(id, point_id(12, 4, &long));
    let other = vec![("file".to_string(), format!("{}z", "y".repeat(300)))];
    assert_ne!(
        id,
        point_id(12, 4, &other),
        "a cut id ends in a hash of the whole"
    );
}

#[test]
fn short_names_are_the_shortest_unique_suffix() {
    let keys: Vec<Vec<Seg>> = [
        "experiment.0.eta",
        "experiment.1.eta",
        "graph.agents",
        "seed",
        "experiment.*.compressor",
    ]
    .iter()
    .map(|s| key(s))
    .collect();
    assert_eq!(
        short_names(&keys),
        ["0.eta", "1.eta", "agents", "seed", "compressor"]
    );
    let keys = vec![key("experiment[F-C1].eta")];
    assert_eq!(short_names(&keys), ["eta"]);
}

#[test]
fn csv_fields_and_floats() {
    assert_eq!(csv_field("abc"), "abc");
    assert_eq!(
        csv_field("{ k = 1, kind = \"top-k\" }"),
        "\"{ k = 1, kind = \"\"top-k\"\" }\""
    );
    assert_eq!(csv_field(""), "");
    assert_eq!(csv_float(0.25), "0.25");
    assert_eq!(csv_float(1e-7), "1e-7");
    assert_eq!(csv_float(2.5e20), "2.5e20");
    assert_eq!(csv_float(f64::NAN), "");
    assert_eq!(csv_float(0.0), "0");
    assert_eq!("1e-7".parse::<f64>().unwrap(), 1e-7);
}

#[test]
fn grid_points_validate_against_the_config_schema() {
    let base = Value::try_from(Config::paper()).unwrap();
    let dir = std::env::temp_dir();
    let ok = [grid_key(
        "experiment[CP-SGD-F-C1].eta",
        vec![Value::Float(0.02)],
    )];
    let c = point_plan(&base, &ok, &[0], None, &dir).unwrap().config;
    assert_eq!(
        c.experiments[2].eta,
        Some(shared::config::Param::Number(0.02))
    );
    let typo = [
        grid_key("seed", vec![Value::Integer(2)]),
        grid_key("experiment.0.etaa", vec![Value::Float(0.05)]),
    ];
    let (i, m) = point_plan(&base, &typo, &[0, 0], None, &dir).unwrap_err();
    assert_eq!(i, Some(1));
    assert!(m.contains("etaa"), "{m}");
    let zero = [grid_key(
        "experiment.1.compressor",
        vec![tree("kind = \"top-k\"\nk = 0\n")],
    )];
    let (i, m) = point_plan(&base, &zero, &[0], None, &dir).unwrap_err();
    assert_eq!(i, Some(0));
    assert!(m.contains("k: must be in 1..=10"), "{m}");
    let keep = ["CP-SGD-F-C1".to_string()];
    let c = point_plan(&base, &ok, &[0], Some(&keep), &dir)
        .unwrap()
        .config;
    assert_eq!(c.experiments.len(), 1);
}
