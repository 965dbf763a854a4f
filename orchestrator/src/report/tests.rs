//! Rendering synthetic run folders: every file is written, is well-formed,
//! names every experiment, and is the same bytes when drawn again.

use super::*;
use crate::process::latency::write_hlog;
use crate::summary::Percentiles;
use crate::summary::{Claim, Verdict};
use crate::summary::{ExperimentSummary, GraphSummary, Latency, Summary};
use hdrhistogram::Histogram;
use shared::algorithm::Algorithm;
use shared::compress::CompressorSpec;
use shared::metrics::{TRACE_HEADER, TraceRow};
use shared::schedule::Schedule;
use std::time::Duration;

/// A scratch folder removed on drop.
struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!(
            "cpsgd-report-unit-{}-{name}-{n}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn experiment(name: &str, status: &str) -> ExperimentSummary {
    ExperimentSummary {
        name: name.into(),
        algorithm: Algorithm::CpSgd {
            eta: Schedule::constant(0.05),
            gamma: Schedule::constant(4.0),
            omega: Schedule::constant(0.5),
            alpha_x: Schedule::constant(0.2),
        },
        compressor: CompressorSpec::TopK { k: 2 },
        label: "cp-sgd · top-2".into(),
        status: serde_json::from_value(serde_json::json!(status)).unwrap(),
        error: (status != "ok").then(|| format!("{name} went <wrong> & stopped")),
        rounds: 20,
        rounds_completed: 20,
        final_residual: 0.5,
        min_residual: 0.4,
        bits: 1000,
        wire_bytes: 4000,
        payload_bytes: 10,
        message_bytes: 50,
        message_bits: 80,
        messages_per_round: Some(1.0),
        rounds_with_messages: Some(20),
        vectors_per_message: Some(1),
        outside_theory: None,
        trigger: None,
        messages_skipped: None,
        test_accuracy: None,
        test_loss: None,
        train_loss: None,
        rounds_to_target: Some(7),
        bits_to_target: Some(500),
        wire_bytes_to_target: Some(2000),
        seconds_to_target: Some(0.007),
        time_s: 0.02,
        links: None,
        wall_seconds: 0.01,
        rounds_per_second: None,
        latency: None,
        bytes_published: None,
        bytes_delivered: None,
        agent_peak_rss_kib: None,
        clock_anomalies: None,
        seeds: Vec::new(),
        stats: None,
    }
}

fn summary(engine: &str, experiments: Vec<ExperimentSummary>) -> Summary {
    Summary {
        cpsgd_version: "0.1.0".into(),
        status: crate::summary::RunStatus::Partial,
        partial: true,
        reason: Some("stopped by <SIGINT>".into()),
        engine: serde_json::from_value(serde_json::json!(engine)).unwrap(),
        transport: (engine == "processes").then_some(node::protocol::TransportKind::Iceoryx2),
        config_source: "test & \"config\"".into(),
        agents: 4,
        dim: 6,
        rounds: 20,
        seed: 1,
        graph: GraphSummary {
            kind: shared::config::GraphKind::Ring,
            edges: 4,
            max_degree: 2,
            laplacian_lambda2: 2.0,
            mixing_spectral_gap: 0.33,
        },
        x_star: vec![0.1, f64::NAN],
        x_star_file: None,
        sweep_page: None,
        clock_offsets: Vec::new(),
        f_star: 0.6,
        optimum_grad_norm: 1e-12,
        optimum: None,
        dynamics: None,
        network: None,
        target_residual: 1.0,
        target_relative: None,
        target_test_accuracy: None,
        initial_residual: 26.0,
        wall_seconds: 0.5,
        experiments,
        claims: vec![Claim {
            claim: "CP-SGD-T converges faster than Choco-SGD".into(),
            subject: "T-tuned".into(),
            as_printed: false,
            verdict: Verdict::Mixed,
            evidence: "to R_k < 1: 3 rounds vs 4 rounds <evidence>".into(),
            seeds: Vec::new(),
        }],
        seeds: Vec::new(),
    }
}

fn rows(n: u64, residual: impl Fn(u64) -> f64) -> Vec<TraceRow> {
    let mut min = f64::INFINITY;
    (0..n)
        .map(|k| {
            let r = residual(k);
            if r < min || min.is_nan() {
                min = r;
            }
            TraceRow {
                round: k,
                residual: r,
                min_residual: min,
                consensus_error: 0.0,
                grad_norm_sq: 0.0,
                suboptimality: 0.0,
                bits: k * 320,
                wire_bytes: k * 4 * 50,
                time_s: k as f64 * 1e-3,
                active_edges: None,
                messages_skipped: None,
                train_loss: 0.0,
                test_loss: None,
                test_accuracy: None,
            }
        })
        .collect()
}

fn write_trace(dir: &Path, name: &str, rows: &[TraceRow]) {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let mut text = format!("{TRACE_HEADER}\n");
    for r in rows {
        text += &r.csv();
        text.push('\n');
    }
    std::fs::write(d.join("trace.csv"), text).unwrap();
}

fn write_summary(dir: &Path, s: &Summary) {
    let json = serde_json::to_string_pretty(s).unwrap();
    std::fs::write(dir.join("summary.json"), json).unwrap();
    // markup in a config is the page's text, never its elements
    std::fs::write(dir.join("config.toml"), "rounds = 20 # <&> <i>\n").unwrap();
    std::fs::write(
        dir.join(WRITTEN_CONFIG),
        "# as the user wrote it <&> <i>\nrounds = 20\n",
    )
    .unwrap();
}

/// Every edge case in one folder: a normal curve, an identical one, zero,
/// negative and NaN residuals, a single row, a failed experiment without a
/// trace, a damaged row.
fn edge_case_folder(engine: &str) -> (Dir, Vec<String>) {
    let d = Dir::new(engine);
    let names = ["A<&>", "same-as-A", "zeros", "single", "failed", "damaged"];
    let mut exps: Vec<ExperimentSummary> = names.iter().map(|n| experiment(n, "ok")).collect();
    exps[4] = experiment("failed", "failed");
    exps[4].final_residual = f64::NAN;
    exps[4].min_residual = f64::NAN;
    exps[4].rounds_to_target = None;
    write_trace(&d.0, names[0], &rows(21, |k| 10.0 / (k + 1) as f64));
    write_trace(&d.0, names[1], &rows(21, |k| 10.0 / (k + 1) as f64));
    write_trace(
        &d.0,
        names[2],
        &rows(21, |k| match k % 4 {
            0 => 0.0,
            1 => -1.0,
            2 => f64::NAN,
            _ => 1e-300,
        }),
    );
    write_trace(&d.0, names[3], &rows(1, |_| 3.0));
    write_trace(&d.0, names[5], &rows(5, |k| 2.0 + k as f64));
    let damaged = d.0.join(names[5]).join("trace.csv");
    let mut t = std::fs::read_to_string(&damaged).unwrap();
    t += "5,1.0,1.0,0,0"; // a half-written last line
    std::fs::write(&damaged, t).unwrap();
    write_summary(&d.0, &summary(engine, exps));
    (d, names.iter().map(|s| s.to_string()).collect())
}

fn read_all(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

fn check_files(paths: &[PathBuf], names: &[String]) {
    let files: Vec<String> = paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        files,
        [
            "residual_vs_round.svg",
            "residual_vs_bits.svg",
            "residual_vs_wire_bytes.svg",
            "residual_vs_time.svg",
            "convergence.svg",
            "bytes_per_round.svg",
            "latency.svg",
            "phases.svg",
            "index.html"
        ]
    );
    for p in paths {
        let text = std::fs::read_to_string(p).unwrap();
        if p.extension().unwrap() == "svg" {
            let doc = roxmltree::Document::parse(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let all: String = doc
                .descendants()
                .filter(|n| n.is_text())
                .filter_map(|n| n.text())
                .collect();
            for n in names {
                assert!(
                    all.contains(n.as_str()),
                    "{} does not name {n}",
                    p.display()
                );
            }
        } else {
            check_page(&text, names);
        }
    }
}

/// The edge-case folder's index.html, read as a parsed page.
fn check_page(html: &str, names: &[String]) {
    let page = super::parsed::Page::parse(html);
    let rows = page.texts("#results td.name");
    for n in names {
        assert!(rows.contains(n), "no results row {n}: {rows:?}");
    }
    assert!(!html.contains("http://") && !html.contains("https://"));
    assert!(!page.has("script"));
    assert!(!page.has("#config i"), "a config's markup stays text");
    let run = page.all("#config details[open] pre");
    let run: Vec<String> = run.into_iter().map(|e| e.text().collect()).collect();
    assert_eq!(run, ["rounds = 20 # <&> <i>\n"], "the config as run, open");
    let written = page.all("#config details:not([open])");
    assert_eq!(written.len(), 1, "the config as written, collapsed");
    let summary: String = written[0]
        .select(&scraper::Selector::parse("summary").unwrap())
        .flat_map(|e| e.text())
        .collect();
    assert!(summary.starts_with("The config as written"), "{summary}");
    let text: String = written[0].text().collect();
    assert!(text.contains("# as the user wrote it <&> <i>\nrounds = 20"));
    assert!(page.has("section#budget"), "equal budgets");
    let words = page.text();
    assert!(words.contains("holds only in part"));
    assert!(words.contains("a tuned row, not in the paper"));
    assert!(words.contains(
        "Partial run: it stopped before every experiment finished. Stopped by <SIGINT>."
    ));
    assert!(words.contains("failed went <wrong> & stopped"));
}

#[test]
fn edge_cases_render_without_panicking_and_deterministically() {
    let (d, names) = edge_case_folder("in-process");
    let first = render(&d.0).unwrap();
    check_files(&first, &names);
    let a = read_all(&first);
    let second = render(&d.0).unwrap();
    assert_eq!(first, second);
    assert_eq!(a, read_all(&second), "the same folder gives the same bytes");
    let latency = std::fs::read_to_string(&first[6]).unwrap();
    assert!(latency.contains("no latency figures for an in-process run"));
    let round = std::fs::read_to_string(&first[0]).unwrap();
    let legend = svg_texts(&round, "text");
    assert!(
        legend
            .iter()
            .any(|t| t == "same-as-A · 1×1 (same curve as A<&>)"),
        "{legend:?}"
    );
    // hover text on the lines and the target markers
    let hovers = svg_texts(&round, "title");
    assert!(
        hovers
            .iter()
            .any(|t| t.starts_with("same-as-A · 1×1 (same curve as A<&>); A<&>: last R_k = ")),
        "{hovers:?}"
    );
    assert!(
        hovers
            .iter()
            .any(|t| t.contains("R_k = 9.091e-1 < 1 first at round 10")),
        "{hovers:?}"
    );
    let phases = std::fs::read_to_string(&first[7]).unwrap();
    assert!(phases.contains("no phase is timed on its own"));
    let hovers = svg_texts(&phases, "title");
    assert!(
        hovers
            .iter()
            .any(|t| t == "A<&>: round, modelled 1000.0 µs"),
        "{hovers:?}"
    );
}

/// The text of every `tag` element of an SVG, which must parse, without
/// the whitespace around it.
fn svg_texts(svg: &str, tag: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).expect("the SVG parses");
    doc.descendants()
        .filter(|n| n.has_tag_name(tag))
        .map(|n| {
            let t: String = n
                .descendants()
                .filter(|t| t.is_text())
                .filter_map(|t| t.text())
                .collect();
            t.trim().to_string()
        })
        .collect()
}

#[test]
fn process_runs_plot_percentile_distributions_from_hlogs() {
    let (d, names) = edge_case_folder("processes");
    // latency for the first two experiments only; the rest are noted
    let mut s = load(&d.0).unwrap().summary;
    for (k, e) in s.experiments.iter_mut().enumerate().take(2) {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for v in 1..=200u64 {
            h.record(v * 1000 * (k as u64 + 1)).unwrap();
        }
        let p = Percentiles::of(&h);
        e.latency = Some(Latency {
            round_time: p,
            exchange: p,
            message: p,
            gradient: p,
            encode: p,
            wait: p,
            decode: p,
            step: p,
        });
        e.rounds_per_second = Some(1234.5);
        let folder = d.0.join(&e.name);
        let entries: Vec<(String, &Histogram<u64>, Duration)> = (0..4)
            .map(|i| (format!("agent{i}"), &h, Duration::from_millis(10)))
            .collect();
        write_hlog(&folder.join("round_time.hlog"), "round time", &entries).unwrap();
        let edges: Vec<(String, &Histogram<u64>, Duration)> = (0..4)
            .map(|i| {
                (
                    format!("{}-to-{i}", (i + 1) % 4),
                    &h,
                    Duration::from_millis(10),
                )
            })
            .collect();
        write_hlog(&folder.join("message.hlog"), "message latency", &edges).unwrap();
    }
    write_summary(&d.0, &s);
    let paths = render(&d.0).unwrap();
    check_files(&paths, &names);
    let latency = std::fs::read_to_string(&paths[6]).unwrap();
    let labels = svg_texts(&latency, "text");
    for tick in ["0%", "90%", "99%", "99.9%", "99.99%", "max"] {
        assert!(labels.iter().any(|t| t == tick), "tick {tick}: {labels:?}");
    }
    assert!(latency.contains("round time, all agents"));
    assert!(latency.contains("message latency, all directed edges"));
    assert!(latency.contains("no latency curves for zeros"));
    let phases = std::fs::read_to_string(&paths[7]).unwrap();
    for p in [
        "gradient",
        "encode",
        "wait",
        "decode",
        "step",
        "median round",
    ] {
        assert!(
            svg_texts(&phases, "text").contains(&p.to_string()),
            "legend {p}"
        );
    }
    // the first experiment's phases are 1..=200 µs: median 100 µs each
    let hovers = svg_texts(&phases, "title");
    for want in ["A<&>: wait 100.0 µs", "A<&>: median round 100.0 µs"] {
        assert!(hovers.iter().any(|t| t == want), "{want}: {hovers:?}");
    }
    assert!(
        phases.contains("no phase times (ok)"),
        "zeros has no latency"
    );
    let page = super::parsed::Page::parse(&std::fs::read_to_string(&paths[8]).unwrap());
    assert!(
        page.texts("#results th")
            .contains(&"round time p99, µs".to_string())
    );
    assert!(
        page.texts("#results td")
            .iter()
            .any(|t| t.contains("1234.5"))
    );
    let again = render(&d.0).unwrap();
    assert_eq!(read_all(&paths), read_all(&again));
}

#[test]
fn a_folder_without_summary_is_refused() {
    let d = Dir::new("empty");
    let err = render(&d.0).unwrap_err();
    assert!(format!("{err:#}").contains("no summary.json"), "{err:#}");
    std::fs::write(d.0.join("summary.json"), "{\"not\": \"a summary\"}").unwrap();
    assert!(render(&d.0).is_err());
}

#[test]
fn nan_figures_written_as_null_read_back_as_nan() {
    let mut e = experiment("x", "failed");
    e.final_residual = f64::NAN;
    e.min_residual = f64::INFINITY;
    let s = summary("in-process", vec![e]);
    let json = serde_json::to_string(&s).unwrap();
    assert!(json.contains("\"final_residual\":null"));
    let back = crate::summary::parse(&json).unwrap();
    assert!(back.experiments[0].final_residual.is_nan());
    assert!(back.experiments[0].min_residual.is_nan());
    assert!(back.x_star[1].is_nan());
    assert_eq!(back.x_star[0], 0.1);
}

/// A classifier's run without x*: the page leads with the test accuracy
/// figures and leaves the residual figures out; every SVG is well-formed.
#[test]
fn a_classifier_without_x_star_gets_accuracy_figures_instead_of_residuals() {
    let d = Dir::new("classifier");
    let names = ["mlp-a", "mlp-b"];
    let mut exps: Vec<ExperimentSummary> = names.iter().map(|n| experiment(n, "ok")).collect();
    for (i, (e, name)) in exps.iter_mut().zip(names).enumerate() {
        let trace: Vec<TraceRow> = rows(21, |_| f64::NAN)
            .into_iter()
            .map(|r| TraceRow {
                test_accuracy: Some(1.0 - 0.9 / (1.0 + r.round as f64 * (i + 1) as f64)),
                test_loss: Some(1.0 / (1.0 + r.round as f64)),
                ..r
            })
            .collect();
        e.test_accuracy = trace.last().and_then(|r| r.test_accuracy);
        write_trace(&d.0, name, &trace);
    }
    let mut s = summary("in-process", exps);
    s.f_star = f64::NAN;
    s.target_test_accuracy = Some(0.9);
    write_summary(&d.0, &s);
    let paths = super::render(&d.0).unwrap();
    let files: Vec<String> = paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        files[..4],
        [
            "accuracy_vs_round.svg",
            "accuracy_vs_bits.svg",
            "accuracy_vs_wire_bytes.svg",
            "accuracy_vs_time.svg"
        ]
    );
    assert!(
        !files.iter().any(|f| f.starts_with("residual")),
        "{files:?}"
    );
    for p in &paths[..4] {
        let text = std::fs::read_to_string(p).unwrap();
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            text.contains("mlp-a") && text.contains("mlp-b"),
            "{}",
            p.display()
        );
        assert!(
            text.contains("first reaches the target"),
            "{}: a target dot",
            p.display()
        );
    }
    let page = std::fs::read_to_string(d.0.join(super::INDEX)).unwrap();
    assert!(
        page.contains("The test accuracy at x̄"),
        "the budget table compares accuracy"
    );
}
