use super::with_x_star;
use super::*;
use crate::summary::experiment::label;
use shared::algorithm::Algorithm;
use shared::compress::CompressorSpec;
use shared::engine::Instance;
use shared::metrics::Progress;

#[test]
fn each_experiment_says_what_it_sends_and_where_its_analysis_stops() {
    let experiments = [
        (
            "lead-top2",
            "lead",
            "{ kind = \"top-k\", k = 2 }",
            "gamma = 1.0\nalpha = 0.05",
        ),
        (
            "lead-qsgd",
            "lead",
            "{ kind = \"qsgd\", levels = 4 }",
            "gamma = 1.0\nalpha = 0.05",
        ),
        (
            "beer-top2",
            "beer",
            "{ kind = \"top-k\", k = 2 }",
            "gamma = 0.3",
        ),
        (
            "sparq-top2",
            "sparq-sgd",
            "{ kind = \"top-k\", k = 2 }",
            "gamma = 0.5\nsync_every = 7",
        ),
        ("dsgd-top2", "dsgd", "{ kind = \"top-k\", k = 2 }", ""),
    ];
    let mut text = "rounds = 9\nseed = 1\n[problem]\nkind = \"logistic-nonconvex\"\ndim = 10\n\
                    samples_per_agent = 20\nnoise_variance = 0.0\n[graph]\nkind = \"paper\"\n"
        .to_string();
    for (name, algorithm, compressor, keys) in experiments {
        text += &format!(
            "[[experiment]]\nname = \"{name}\"\nalgorithm = \"{algorithm}\"\n\
             compressor = {compressor}\neta = 0.05\n{keys}\n"
        );
    }
    let plan = shared::config::Plan::resolve(shared::config::Config::parse(&text).unwrap());
    let inst = Instance::new(plan.unwrap()).unwrap();
    // (messages per round, rounds with messages, vectors, label, outside the analysis)
    let want = [
        (
            1.0,
            8,
            1,
            "1×1",
            Some("LEAD's analysis (Liu et al., ICLR 2021) assumes an unbiased"),
        ),
        (1.0, 8, 1, "1×1", None),
        (1.0, 9, 2, "1×2", None),
        (1.0 / 7.0, 1, 1, "1/7×1", None),
        (
            1.0,
            9,
            1,
            "1×1",
            Some("DSGD's analysis (Lian et al., NeurIPS 2017) assumes exact"),
        ),
    ];
    for (i, (rate, rounds, vectors, label, outside)) in want.into_iter().enumerate() {
        let progress = Progress::new(1.0, 9);
        let e = experiment_summary(&inst, i, &progress, Status::Ok, None, 0.0);
        let json = serde_json::to_string(&e).unwrap();
        let parsed: ExperimentSummary = serde_json::from_str(&json).unwrap();
        let name = &parsed.name;
        assert_eq!(parsed.messages_per_round, Some(rate), "{name}");
        assert_eq!(parsed.rounds_with_messages, Some(rounds), "{name}");
        assert_eq!(parsed.vectors_per_message, Some(vectors), "{name}");
        assert_eq!(parsed.traffic_label().as_deref(), Some(label), "{name}");
        assert_eq!(parsed.legend_label(), format!("{name} · {label}"));
        match (outside, &parsed.outside_theory) {
            (None, None) => {}
            (Some(start), Some(line)) => assert!(line.starts_with(start), "{name}: {line}"),
            (want, got) => panic!("{name}: outside the analysis {got:?}, expected {want:?}"),
        }
    }
}

/// A summary of one experiment whose entry is `entry`.
fn one_experiment(entry: serde_json::Value) -> String {
    let mut s = serde_json::to_value(with_x_star(vec![0.0])).unwrap();
    let mut e = serde_json::json!({
        "name": "a", "status": "ok", "rounds": 1, "rounds_completed": 1,
        "final_residual": 0.1, "min_residual": 0.1, "bits": 8, "wire_bytes": 48,
        "payload_bytes": 8, "message_bytes": 48, "message_bits": 8,
        "rounds_to_target": null, "bits_to_target": null,
        "wire_bytes_to_target": null, "wall_seconds": 0.0
    });
    e.as_object_mut()
        .unwrap()
        .extend(entry.as_object().unwrap().clone());
    s["experiments"] = serde_json::json!([e]);
    s.to_string()
}

#[test]
fn an_experiment_records_its_algorithm_and_compressor_as_data() {
    let algorithm = Algorithm::SparqSgd {
        eta: shared::schedule::Schedule {
            scale: 0.05,
            power: -0.5,
        },
        gamma: shared::schedule::Schedule::constant(0.2),
        sync_every: 4,
    };
    let compressor = CompressorSpec::BBit { bits: 4 };
    let text = one_experiment(serde_json::json!({
        "algorithm": algorithm, "compressor": compressor,
        "label": label(&algorithm, &compressor),
    }));
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let e = &json["experiments"][0];
    assert_eq!(
        e["algorithm"],
        serde_json::json!({ "kind": "sparq-sgd", "eta": { "scale": 0.05, "power": -0.5 },
                            "gamma": { "scale": 0.2, "power": 0.0 }, "sync_every": 4 })
    );
    assert_eq!(
        e["compressor"],
        serde_json::json!({ "kind": "b-bit", "bits": 4 })
    );
    assert_eq!(e["label"], "sparq-sgd · 4-bit");
    let back = parse(&text).unwrap();
    assert_eq!(back.experiments[0].algorithm, algorithm);
    assert_eq!(back.experiments[0].compressor, compressor);
}

#[test]
fn a_summary_with_labels_for_data_names_the_field_and_says_to_re_run() {
    let old = one_experiment(serde_json::json!({
        "algorithm": "cp-sgd", "compressor": "top-2"
    }));
    let err = parse(&old).unwrap_err().to_string();
    assert!(
        err.starts_with("experiments[0].algorithm = \"cp-sgd\" is a label"),
        "{err}"
    );
    assert!(err.contains("re-run the config"), "{err}");
    let old = one_experiment(serde_json::json!({
        "algorithm": { "kind": "dsgd", "eta": { "scale": 0.1 } }, "compressor": "identity",
        "label": "dsgd · identity"
    }));
    let err = parse(&old).unwrap_err().to_string();
    assert!(
        err.starts_with("experiments[0].compressor = \"identity\" is a label"),
        "{err}"
    );
    // anything else that is not a summary says so
    let err = parse("{\"experiments\": 3}").unwrap_err().to_string();
    assert!(err.starts_with("not a cpsgd summary"), "{err}");
}
