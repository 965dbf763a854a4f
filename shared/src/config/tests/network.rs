use super::*;

fn with_network(table: &str) -> String {
    format!("{BASE}\n[network]\n{table}\n")
}

#[test]
fn bad_network_values_name_their_key() {
    let cases: &[(&str, &str)] = &[
        ("bandwidth_mbps = 0", "network.bandwidth_mbps"),
        ("bandwidth_mbps = -1", "network.bandwidth_mbps"),
        ("bandwidth_mbps = nan", "network.bandwidth_mbps"),
        ("bandwidth_mbps = inf", "network.bandwidth_mbps"),
        ("bandwidth_mbps = 1\nlatency_us = -1", "network.latency_us"),
        ("bandwidth_mbps = 1\nlatency_us = nan", "network.latency_us"),
        ("bandwidth_mbps = 1\njitter_us = -3", "network.jitter_us"),
        ("bandwidth_mbps = 1\nmedium = \"mesh\"", "network.medium"),
        ("bandwidth_mbps = 1\nspeed = 3", "speed"),
        ("latency_us = 1", "bandwidth_mbps"),
        ("bandwidth_mbps = 1\ncompute_us = -1", "network.compute_us"),
        (
            "bandwidth_mbps = 1\ncompute = \"measured\"\ncompute_us = 4",
            "network.compute_us",
        ),
        (
            "bandwidth_mbps = 1\ncompute = \"guessed\"",
            "network.compute",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 2]\nbandwidth_mbps = 3",
            "network.link[0].between",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 9]",
            "network.link[0].between",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [1, 1]",
            "network.link[0].between",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 1]\nbandwidth_mbps = 0",
            "network.link[0].bandwidth_mbps",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 1]\nlatency_us = nan",
            "network.link[0].latency_us",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 1]\n[[network.link]]\nbetween = [1, 0]",
            "network.link[1].between",
        ),
        (
            "bandwidth_mbps = 1\n[[network.link]]\nbetween = [0, 1]\nwidth = 3",
            "width",
        ),
    ];
    for (table, key) in cases {
        let e = err_of(&with_network(table));
        assert!(e.contains(key), "{table:?}: {e:?} does not name {key}");
    }
}

#[test]
fn the_network_table_resolves_into_the_link_model() {
    use crate::links::{Compute, Medium};
    let plan = Plan::resolve(Config::parse(BASE).unwrap()).unwrap();
    assert_eq!(plan.network, None, "no [network]: no model");
    let text = with_network(
        "latency_us = 500\nbandwidth_mbps = 100\njitter_us = 3\nmedium = \"shared-uplink\"\n\
         compute_us = 40\n[[network.link]]\nbetween = [0, 3]\nbandwidth_mbps = 10\n\
         latency_us = 20000\n[[network.link]]\nbetween = [1, 2]\ndirected = true\njitter_us = 0",
    );
    let net = Plan::resolve(Config::parse(&text).unwrap())
        .unwrap()
        .network
        .unwrap();
    assert_eq!(net.medium, Medium::SharedUplink);
    assert_eq!(net.compute, Compute::Fixed(40_000));
    assert_eq!(
        (
            net.default.bandwidth_bps,
            net.default.latency_ns,
            net.default.jitter_ns
        ),
        (1e8, 500_000, 3_000)
    );
    for (a, b) in [(0, 3), (3, 0)] {
        let l = net.link(a, b);
        assert_eq!(
            (l.bandwidth_bps, l.latency_ns, l.jitter_ns),
            (1e7, 20_000_000, 3_000)
        );
    }
    assert_eq!(net.link(1, 2).jitter_ns, 0);
    assert_eq!(net.link(2, 1), net.default, "directed: one way only");
    let measured = with_network("bandwidth_mbps = 1\ncompute = \"measured\"");
    let net = Plan::resolve(Config::parse(&measured).unwrap())
        .unwrap()
        .network
        .unwrap();
    assert_eq!(net.compute, Compute::Measured);
}
