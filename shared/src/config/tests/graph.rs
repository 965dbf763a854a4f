use super::*;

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
fn a_torus_too_large_to_multiply_is_an_error() {
    let text = BASE.replace(
        "kind = \"ring\"\nagents = 4",
        "kind = \"torus\"\nrows = 4294967296\ncols = 4294967296",
    );
    assert!(err_of(&text).contains("graph.rows"));
    let text = BASE.replace(
        "kind = \"ring\"\nagents = 4",
        "kind = \"torus\"\nrows = 4294967296\ncols = 4294967296\nagents = 4",
    );
    assert!(err_of(&text).contains("graph.agents"));
}

#[test]
fn a_dense_graph_of_many_agents_resolves_quickly() {
    // duplicate-edge detection is O(edges), not O(edges x degree)
    let text = BASE.replace(
        "kind = \"ring\"\nagents = 4",
        "kind = \"complete\"\nagents = 2000",
    );
    let t = std::time::Instant::now();
    let plan = Plan::resolve(Config::parse(&text).unwrap()).unwrap();
    assert_eq!(plan.graph.edge_count(), 2000 * 1999 / 2);
    assert!(
        t.elapsed() < std::time::Duration::from_secs(30),
        "{:?}",
        t.elapsed()
    );
}
