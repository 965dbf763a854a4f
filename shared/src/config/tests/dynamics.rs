use super::*;

fn with_dynamics(graph_extra: &str, tables: &str) -> String {
    let base = BASE.replacen("agents = 4", &format!("agents = 4\n{graph_extra}"), 1);
    format!("{base}\n{tables}\n")
}

#[test]
fn bad_dynamics_values_name_their_key() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "",
            "[[dynamics.straggler]]\nagent = 4",
            "dynamics.straggler[0].agent",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\nslowdown = 0.5",
            "dynamics.straggler[0].slowdown",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\nslowdown = nan",
            "dynamics.straggler[0].slowdown",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\n[[dynamics.straggler]]\nagent = 1",
            "dynamics.straggler[1].agent",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\ndelay_us = { distribution = \"exponential\", mean = -2 }",
            "dynamics.straggler[0].delay_us.mean",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\ndelay_us = { distribution = \"uniform\", min = 5, max = 2 }",
            "dynamics.straggler[0].delay_us.max",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\ndelay_us = { distribution = \"pareto\", mean = 2 }",
            "dynamics.straggler[0].delay_us",
        ),
        (
            "",
            "[[dynamics.straggler]]\nagent = 1\ndelay_us = { distribution = \"constant\", mean = 2 }",
            "mean",
        ),
        ("", "[[dynamics.straggler]]\nagents = 1", "agents"),
        (
            "",
            "[[dynamics.link_down]]\nbetween = [0, 2]\nrounds = [1, 3]",
            "dynamics.link_down[0].between",
        ),
        (
            "",
            "[[dynamics.link_down]]\nbetween = [0, 7]\nrounds = [1, 3]",
            "dynamics.link_down[0].between",
        ),
        (
            "",
            "[[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [3, 3]",
            "dynamics.link_down[0].rounds",
        ),
        (
            "",
            "[[dynamics.link_down]]\nbetween = [0, 1]\nevery = 0",
            "dynamics.link_down[0].every",
        ),
        (
            "",
            "[[dynamics.link_down]]\nbetween = [0, 1]",
            "dynamics.link_down[0].rounds",
        ),
        ("", "[dynamics]\nslow = 1", "slow"),
        (
            "time_varying = { edge_probability = 1.5 }",
            "",
            "graph.time_varying.edge_probability",
        ),
        (
            "time_varying = { edge_probability = nan }",
            "",
            "graph.time_varying.edge_probability",
        ),
        ("time_varying = { p = 0.5 }", "", "graph.time_varying"),
        ("time_varying = \"one-peer-ring\"", "", "graph.time_varying"),
        // a ring of 4 lacks the hypercube's edges 0-2 and 1-3
        (
            "time_varying = \"one-peer-hypercube\"",
            "",
            "graph.time_varying",
        ),
    ];
    for (graph_extra, tables, key) in cases {
        let e = err_of(&with_dynamics(graph_extra, tables));
        assert!(
            e.contains(key),
            "{graph_extra:?} {tables:?}: {e:?} does not name {key}"
        );
    }
    let six = BASE.replacen("agents = 4", "agents = 6", 1);
    let e = err_of(&six.replacen("kind = \"ring\"", "kind = \"hypercube\"", 1));
    assert!(
        e.starts_with("graph.agents:") && e.contains("power of two"),
        "{e}"
    );
    let e = err_of(&six.replacen(
        "agents = 6",
        "agents = 6\ntime_varying = \"one-peer-hypercube\"",
        1,
    ));
    assert!(
        e.starts_with("graph.time_varying:") && e.contains("power of two"),
        "{e}"
    );
}

#[test]
fn the_dynamics_resolve_into_the_derivation() {
    use crate::dynamics::{Delay, Outage, Straggler, Topology};
    let plan = Plan::resolve(Config::parse(BASE).unwrap()).unwrap();
    assert_eq!(plan.dynamics, None, "no dynamics: nothing changes");
    let text = with_dynamics(
        "time_varying = \"random-matching\"",
        "[[dynamics.straggler]]\nagent = 3\nslowdown = 4.0\n\
         delay_us = { distribution = \"exponential\", mean = 200 }\n\
         [[dynamics.link_down]]\nbetween = [3, 0]\nrounds = [500, 800]\n\
         [[dynamics.link_down]]\nbetween = [1, 2]\nevery = 10",
    );
    let d = Plan::resolve(Config::parse(&text).unwrap())
        .unwrap()
        .dynamics
        .unwrap();
    assert_eq!(d.topology, Topology::RandomMatching);
    assert_eq!(
        d.outages,
        [
            Outage {
                a: 0,
                b: 3,
                from: 500,
                to: 800,
                every: 1
            },
            Outage {
                a: 1,
                b: 2,
                from: 0,
                to: u64::MAX,
                every: 10
            }
        ]
    );
    assert_eq!(
        d.stragglers[3],
        Some(Straggler {
            slowdown: 4.0,
            delay: Delay::Exponential { mean: 200_000 }
        })
    );
    assert_eq!(d.stragglers.iter().flatten().count(), 1);
    let cube = BASE.replacen(
        "kind = \"ring\"\nagents = 4",
        "kind = \"hypercube\"\nagents = 16\ntime_varying = \"one-peer-hypercube\"",
        1,
    );
    let plan = Plan::resolve(Config::parse(&cube).unwrap()).unwrap();
    assert_eq!(plan.graph.edge_count(), 32);
    assert_eq!(plan.dynamics.unwrap().topology, Topology::OnePeerHypercube);
    let triggered = BASE.replacen(
        "algorithm = \"dsgd\"\neta = 0.1",
        "algorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\neta = 0.1\n\
         gamma = 1\nomega = 1\nalpha_x = 0.5\ntrigger = { scale = 1e-3, power = -1.0 }",
        1,
    );
    let plan = Plan::resolve(Config::parse(&triggered).unwrap()).unwrap();
    assert_eq!(
        plan.experiments[0].params.trigger,
        Some(Schedule {
            scale: 1e-3,
            power: -1.0
        })
    );
    let round_trip = Config::parse(&text).unwrap();
    assert_eq!(Config::parse(&round_trip.to_toml()).unwrap(), round_trip);
}
