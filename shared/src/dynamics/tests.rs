use super::*;

fn dynamics(topology: Topology, outages: Vec<Outage>, n: usize) -> Dynamics {
    Dynamics {
        topology,
        outages,
        stragglers: vec![None; n],
        seed: 7,
    }
}

#[test]
fn the_one_peer_hypercube_gives_the_expected_partner_each_round() {
    let g = Graph::hypercube(16).unwrap();
    let d = dynamics(Topology::OnePeerHypercube, vec![], 16);
    let mut r = RoundGraph::new();
    for round in 0..12u64 {
        r.derive(&g, &d, round);
        assert_eq!(r.edge_count(), 8, "round {round}");
        for i in 0..16 {
            let partner = i ^ (1 << (round % 4));
            assert_eq!(r.neighbors(i), [partner], "agent {i} round {round}");
        }
    }
}

#[test]
fn an_outage_removes_exactly_that_edge_in_exactly_those_rounds() {
    let g = Graph::paper();
    let window = Outage {
        a: 0,
        b: 3,
        from: 5,
        to: 9,
        every: 1,
    };
    let periodic = Outage {
        a: 1,
        b: 2,
        from: 2,
        to: u64::MAX,
        every: 3,
    };
    let d = dynamics(Topology::Static, vec![window, periodic], 6);
    let base = g.edges();
    let mut r = RoundGraph::new();
    for round in 0..20u64 {
        r.derive(&g, &d, round);
        let down_window = (5..9).contains(&round);
        let down_periodic = round >= 2 && (round - 2) % 3 == 0;
        for &(a, b) in &base {
            let want_down =
                ((a, b) == (0, 3) && down_window) || ((a, b) == (1, 2) && down_periodic);
            assert_eq!(r.has_edge(a, b), !want_down, "{a}-{b} in round {round}");
            assert_eq!(r.has_edge(b, a), !want_down, "{b}-{a} in round {round}");
        }
        let up = base.len() - usize::from(down_window) - usize::from(down_periodic);
        assert_eq!(r.edge_count(), up, "round {round}");
    }
}

#[test]
fn random_matching_is_a_maximal_matching_of_the_base_graph_and_varies() {
    let g = Graph::erdos_renyi(12, 0.4, 3).unwrap();
    let d = dynamics(Topology::RandomMatching, vec![], 12);
    let mut r = RoundGraph::new();
    let mut seen = std::collections::BTreeSet::new();
    for round in 0..30u64 {
        r.derive(&g, &d, round);
        let mut edges = Vec::new();
        for i in 0..12 {
            assert!(r.degree(i) <= 1, "agent {i} matched twice in round {round}");
            for &j in r.neighbors(i) {
                assert!(g.neighbors(i).contains(&j), "{i}-{j} is not a base edge");
                if i < j {
                    edges.push((i, j));
                }
            }
        }
        // maximal: every base edge has a matched end
        for (a, b) in g.edges() {
            assert!(
                r.degree(a) == 1 || r.degree(b) == 1,
                "{a}-{b} could be added in round {round}"
            );
        }
        assert_eq!(r.edge_count(), edges.len());
        seen.insert(edges);
    }
    assert!(seen.len() > 5, "only {} matchings in 30 rounds", seen.len());
}

#[test]
fn random_edges_follow_their_probability_and_every_derivation_agrees() {
    let g = Graph::complete(10).unwrap();
    let d = dynamics(Topology::RandomEdges { probability: 0.3 }, vec![], 10);
    let (mut a, mut b) = (RoundGraph::new(), RoundGraph::new());
    let mut up = 0;
    let rounds = 400u64;
    for round in 0..rounds {
        a.derive(&g, &d, round);
        // another agent derives the rounds in another order: the same graph
        b.derive(&g, &d, rounds - 1 - round);
        b.derive(&g, &d, round);
        for i in 0..10 {
            assert_eq!(a.neighbors(i), b.neighbors(i));
        }
        up += a.edge_count();
    }
    let share = up as f64 / (rounds as f64 * 45.0);
    assert!((share - 0.3).abs() < 0.02, "share of edges up {share}");
    let never = dynamics(Topology::RandomEdges { probability: 0.0 }, vec![], 10);
    let always = dynamics(Topology::RandomEdges { probability: 1.0 }, vec![], 10);
    a.derive(&g, &never, 3);
    assert_eq!(a.edge_count(), 0);
    a.derive(&g, &always, 3);
    assert_eq!(a.edge_count(), 45);
}

#[test]
fn round_metropolis_weights_use_the_rounds_degrees() {
    let g = Graph::star(4).unwrap();
    let down = Outage {
        a: 0,
        b: 3,
        from: 0,
        to: 1,
        every: 1,
    };
    let d = dynamics(Topology::Static, vec![down], 4);
    let mut r = RoundGraph::new();
    r.derive(&g, &d, 0);
    assert_eq!(r.metropolis_weight(0, 1), 1.0 / 3.0);
    r.derive(&g, &d, 1);
    assert_eq!(r.metropolis_weight(0, 1), g.metropolis_weight(0, 1));
}

#[test]
fn a_stragglers_extra_time_is_its_slowdown_and_its_keyed_delay() {
    let mut d = dynamics(Topology::Static, vec![], 3);
    d.stragglers[1] = Some(Straggler {
        slowdown: 3.0,
        delay: Delay::Constant(500),
    });
    d.stragglers[2] = Some(Straggler {
        slowdown: 1.0,
        delay: Delay::Exponential { mean: 10_000 },
    });
    assert_eq!(d.straggler_extra_ns(0, 4, 1000), 0);
    assert_eq!(d.straggler_extra_ns(1, 4, 1000), 2500);
    let draws: Vec<u64> = (0..4000)
        .map(|k| d.straggler_extra_ns(2, k, 1000))
        .collect();
    assert_eq!(draws[17], d.straggler_extra_ns(2, 17, 999_999));
    let mean = draws.iter().sum::<u64>() as f64 / draws.len() as f64;
    assert!((mean - 10_000.0).abs() < 600.0, "mean delay {mean}");
    d.stragglers[2] = Some(Straggler {
        slowdown: 1.0,
        delay: Delay::Uniform { min: 100, max: 200 },
    });
    for k in 0..1000 {
        let v = d.straggler_extra_ns(2, k, 0);
        assert!((100..=200).contains(&v), "{v}");
    }
}
