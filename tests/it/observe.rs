//! Watching a live run with iceoryx2's tools: the run folder carries the
//! iceoryx2 config of its prefix, and an outside subscriber of an outbox
//! (what `iox2 service subscribe` is) changes nothing the agents see and
//! cannot stall the run, even when it stops reading.

use crate::support::{Scratch, in_process_reference, run_cpsgd, run_prefix, stderr};
use std::path::Path;
use std::time::{Duration, Instant};

const RUN: &str = r#"
rounds = 5000
seed = 5
log_every = 100
[problem]
kind = "logistic-nonconvex"
samples_per_agent = 20
[graph]
kind = "paper"
[[experiment]]
name = "cp"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2
"#;

/// Waits (bounded) for the run's roster, then for agent `i`'s outbox, and
/// subscribes to it.
fn attach(out: &Path, i: usize) -> node::protocol::observer::Observer {
    let start = Instant::now();
    let prefix = loop {
        if let Some(p) = run_prefix(out) {
            break p;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no roster");
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut observer = node::protocol::observer::Observer::open(&prefix, i).unwrap();
    while !observer.attached() {
        assert!(start.elapsed() < Duration::from_secs(120), "no outbox");
        std::thread::sleep(Duration::from_millis(1));
    }
    observer
}

#[test]
fn observers_change_nothing_and_one_that_stops_reading_stalls_nothing() {
    let s = Scratch::new("observe");
    let cfg = s.write("run.toml", RUN);
    let reference = in_process_reference(&s, &cfg, &[]);
    for reads in [true, false] {
        let out = s.path().join(format!("observed-{reads}"));
        let mut child = crate::support::spawn_run(&cfg, &out, &[]);
        let sub = attach(&out, 0);
        let mut seen = 0u64;
        let mut last_round = None;
        let start = Instant::now();
        loop {
            let ended = child.0.as_mut().unwrap().try_wait().unwrap().is_some();
            // the observer that stops reading takes its first message
            // while the run is live (samples refer to the publisher's
            // memory, gone once the run has ended), then reads no more
            if reads || seen == 0 {
                while let Some(h) = sub.receive().unwrap() {
                    assert_eq!(h.sender, 0);
                    if let Some(r) = last_round {
                        assert!(h.round > r || h.experiment > 0, "rounds in order");
                    }
                    last_round = Some(h.round);
                    seen += 1;
                    if !reads {
                        break;
                    }
                }
            }
            if ended {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(300), "watchdog");
            std::thread::sleep(Duration::from_micros(200));
        }
        let o = crate::support::finish(child, Duration::from_secs(120));
        assert!(o.status.success(), "observer reads={reads}: {}", stderr(&o));
        assert!(seen >= 1, "observer reads={reads} never saw a message");
        let a = crate::support::convergence(&reference, "cp");
        let b = crate::support::convergence(&out, "cp");
        assert!(a == b, "observer reads={reads}: traces differ");
        // the run removed its files, the observer's node's too; leaving
        // now recreates nothing
        drop(sub);
        crate::support::assert_clean(&out);
    }
}

#[test]
fn the_run_folder_holds_the_iceoryx2_config_of_its_prefix() {
    let s = Scratch::new("iox-config");
    let cfg = s.write("run.toml", &RUN.replace("rounds = 5000", "rounds = 20"));
    let out = s.path().join("out");
    let o = run_cpsgd(&["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // the hint is for a terminal; a pipe gets none
    assert!(!stderr(&o).contains("iox2"), "{}", stderr(&o));
    let file = out.join("iceoryx2/config/iceoryx2.toml");
    let prefix = node::protocol::observer::config_file_prefix(&file).unwrap();
    assert_eq!(Some(prefix), run_prefix(&out));
}
