//! Runs that fail: protocol errors, crashed, stopped and hung agents,
//! signals to cpsgd, divergence, leftovers of dead runs, file permissions.
//! Every wait is bounded; no test asserts how fast anything is.

use crate::support::{
    KillOnDrop, Scratch, WATCHDOG, agent_pid, assert_clean, cpsgd, leftovers, run_prefix,
    run_with_watchdog, stderr, summary,
};
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

const SHORT: &str = r#"
rounds = 200
seed = 1
[problem]
kind = "logistic-nonconvex"
samples_per_agent = 20
[graph]
kind = "paper"
[runtime]
round_timeout_ms = 2000
[[experiment]]
name = "cp"
algorithm = "cp-sgd"
compressor = { kind = "top-k", k = 2 }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = 0.2
"#;

fn long() -> String {
    SHORT.replace("rounds = 200", "rounds = 100000000\nlog_every = 100")
}

fn pids(out: &Path) -> Vec<u32> {
    (0..6).filter_map(|i| agent_pid(out, i)).collect()
}

fn alive(pid: u32) -> bool {
    // a zombie is gone for our purposes: its children were reaped by cpsgd
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s.contains(") Z "))
        .unwrap_or(false)
}

fn run_with_fault(s: &Scratch, fault: &str) -> (Output, std::path::PathBuf) {
    let cfg = s.write("short.toml", SHORT);
    let out = s.path().join(fault.replace(':', "_"));
    let mut c = cpsgd();
    c.args([
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ])
    .env("CPSGD_FAULT", fault);
    (run_with_watchdog(c, WATCHDOG), out)
}

#[test]
fn malformed_or_misaddressed_messages_fail_the_run_with_a_protocol_error() {
    let s = Scratch::new("protocol");
    for (kind, detail) in [
        ("corrupt", "not finite"),
        ("wrong-round", "round 55, expected 50"),
        ("wrong-sender", "sender 1002"),
    ] {
        let (o, out) = run_with_fault(&s, &format!("2:50:{kind}"));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{kind}: {err}");
        assert!(
            err.contains("protocol error")
                && err.contains("from agent 2")
                && err.contains("round 50"),
            "{kind}: {err}"
        );
        assert!(err.contains(detail), "{kind}: {err}");
        // the bad message was not used: the trace stops before it
        let trace = std::fs::read_to_string(out.join("cp/trace.csv")).unwrap();
        let last: u64 = trace
            .lines()
            .last()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(last <= 51, "{kind}: trace goes on to round {last}");
        assert_eq!(summary(&out)["partial"], true);
        assert_clean(&out);
    }
}

#[test]
fn an_agent_that_exits_is_named() {
    let s = Scratch::new("exit");
    let (o, out) = run_with_fault(&s, "4:20:exit");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("agent 4") && err.contains("status 3"), "{err}");
    assert_clean(&out);
}

#[test]
fn a_hung_agent_is_named_by_its_neighbours_deadline() {
    let s = Scratch::new("hang");
    let (o, out) = run_with_fault(&s, "3:30:hang");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("agent 3 stopped responding") && err.contains("timed out"),
        "{err}"
    );
    assert!(pids(&out).iter().all(|&p| !alive(p)), "an agent survived");
    assert_clean(&out);
}

/// Starts a long run and waits (bounded) until it has logged rounds.
fn start_long(s: &Scratch, engine: &str) -> (KillOnDrop, std::path::PathBuf) {
    let cfg = s.write("long.toml", &long());
    let out = s.path().join(format!("out-{engine}"));
    let agents = if engine == "processes" { 6 } else { 0 };
    // 4 lines: the header and the 3 rows the tests below rely on
    let child = crate::support::start_run(&cfg, &out, &["--engine", engine], "cp", 4, agents);
    (child, out)
}

#[test]
fn a_stopped_agent_fails_the_run_and_is_named() {
    let s = Scratch::new("sigstop");
    let (child, out) = start_long(&s, "processes");
    let victim = agent_pid(&out, 3).unwrap();
    // SAFETY: stopping a process this test started (through cpsgd).
    unsafe { libc::kill(victim as i32, libc::SIGSTOP) };
    let o = crate::support::finish(child, Duration::from_secs(120));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("agent 3 stopped responding"), "{err}");
    assert!(!alive(victim), "the stopped agent was not killed");
    assert_clean(&out);
}

#[test]
fn sigterm_stops_every_agent_and_keeps_the_rounds_done() {
    let s = Scratch::new("sigterm");
    for engine in ["processes", "in-process"] {
        let (child, out) = start_long(&s, engine);
        let agents = pids(&out);
        let pid = child.0.as_ref().unwrap().id();
        // SAFETY: signalling the process this test started.
        unsafe { libc::kill(pid as i32, libc::SIGTERM) };
        let o = crate::support::finish(child, Duration::from_secs(120));
        assert_ne!(o.status.code(), Some(0), "{engine}");
        assert!(stderr(&o).contains("SIGTERM"), "{engine}: {}", stderr(&o));
        let sum = summary(&out);
        assert_eq!(sum["partial"], true, "{engine}");
        assert!(
            sum["reason"].as_str().unwrap().contains("SIGTERM"),
            "{engine}: {sum}"
        );
        let e = &sum["experiments"][0];
        assert_eq!(e["status"], "stopped", "{engine}");
        // the trace holds every complete logged round and nothing half-written
        let trace = std::fs::read_to_string(out.join("cp/trace.csv")).unwrap();
        assert!(trace.ends_with('\n'));
        let rows: Vec<&str> = trace.lines().skip(1).collect();
        // at least the rows on disk when the signal was sent
        assert!(rows.len() >= 2, "{engine}: {trace}");
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(
                r.split(',').count(),
                shared::metrics::TRACE_HEADER.split(',').count(),
                "{engine}: row {k}: {r}"
            );
            assert!(
                r.starts_with(&format!("{},", k as u64 * 100)),
                "{engine}: row {k}: {r}"
            );
        }
        assert!(
            agents.iter().all(|&p| !alive(p)),
            "{engine}: an agent survived"
        );
        if engine == "processes" {
            assert_clean(&out);
        }
    }
}

#[test]
fn an_agent_killed_during_start_up_is_reported() {
    let s = Scratch::new("early-kill");
    let cfg = s.write(
        "short.toml",
        &SHORT.replace("rounds = 200", "rounds = 100000"),
    );
    let out = s.path().join("out");
    let child = crate::support::spawn_run(&cfg, &out, &[]);
    let start = Instant::now();
    let victim = loop {
        if let Some(p) = agent_pid(&out, 5) {
            break p;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "agents never started"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    // SAFETY: killing a process this test started (through cpsgd).
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let o = crate::support::finish(child, Duration::from_secs(120));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("agent 5"), "{err}");
    assert_clean(&out);
}

#[test]
fn a_run_s_files_are_private_to_its_user() {
    use std::os::unix::fs::{FileTypeExt as _, MetadataExt as _};
    let s = Scratch::new("perms");
    let (child, out) = start_long(&s, "processes");
    let prefix = run_prefix(&out).unwrap();
    let files = leftovers(&prefix);
    assert!(!files.is_empty(), "the running run has files");
    for f in &files {
        let m = std::fs::symlink_metadata(f).unwrap();
        let ft = m.file_type();
        if ft.is_file() || ft.is_socket() {
            assert_eq!(
                m.mode() & 0o077,
                0,
                "{} is mode {:o}",
                f.display(),
                m.mode() & 0o777
            );
        }
    }
    // the prefix carries 64 random bits: two runs never share one
    assert!(prefix.len() >= "cpsgd1x0123456789abcdef_".len());
    drop(child);
}

#[test]
fn divergence_under_the_process_engine_matches_the_in_process_engine() {
    let s = Scratch::new("diverge");
    let text = format!(
        "{SHORT}[[experiment]]\nname = \"too-big-step\"\nalgorithm = \"cp-sgd\"\ncompressor = {{ kind = \"top-k\", k = 2 }}\ngamma = 4.0\nomega = 0.5\neta = 80.0\nalpha_x = 0.2\n[[experiment]]\nname = \"after\"\nalgorithm = \"dsgd\"\neta = 0.05\n"
    );
    let cfg = s.write("div.toml", &text);
    let mut outs = Vec::new();
    for engine in ["processes", "in-process"] {
        let out = s.path().join(engine);
        let mut c = cpsgd();
        c.args([
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
            "--engine",
            engine,
        ]);
        let o = run_with_watchdog(c, WATCHDOG);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{engine}: {err}");
        assert!(
            err.contains("too-big-step")
                && err.contains("diverged")
                && err.contains("agent")
                && err.contains("round"),
            "{err}"
        );
        let sum = summary(&out);
        let st: Vec<&str> = sum["experiments"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["status"].as_str().unwrap())
            .collect();
        assert_eq!(st, ["ok", "diverged", "ok"], "{engine}");
        outs.push(out);
    }
    for e in ["cp", "too-big-step", "after"] {
        assert_eq!(
            crate::support::convergence(&outs[0], e),
            crate::support::convergence(&outs[1], e),
            "{e}"
        );
    }
    assert_clean(&outs[0]);
}

#[test]
fn cpsgd_clean_removes_only_the_leftovers_of_dead_runs() {
    // a pid that cannot be running: beyond the kernel's pid range
    let dead = format!("cpsgd4194999x{:016x}_", 0xdead_beef_u64);
    let live = format!("cpsgd{}x{:016x}_", std::process::id(), 0x1234_u64);
    let shm = Path::new("/dev/shm");
    let dead_file = shm.join(format!("{dead}test.data"));
    let live_file = shm.join(format!("{live}test.data"));
    std::fs::write(&dead_file, b"x").unwrap();
    std::fs::write(&live_file, b"x").unwrap();
    let o = run_with_watchdog(
        {
            let mut c = cpsgd();
            c.arg("clean");
            c
        },
        WATCHDOG,
    );
    let _ = std::fs::remove_file(&live_file);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dead_file.exists(), "the dead run's file is still there");
    assert!(out.contains(&dead), "{out}");
    assert!(out.contains(&format!("left alone: run {live}")), "{out}");
}

#[test]
fn signals_stop_a_64_agent_run_at_any_moment() {
    // the orchestrator of a 64-agent run is busy evaluating every logged
    // round; a stop request must still be seen (the run is long enough
    // that an ignored signal would end in the watchdog)
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/ring64.toml");
    let s = Scratch::new("sig64");
    for (k, (sig, name, rows)) in [
        (libc::SIGINT, "SIGINT", 2),
        (libc::SIGTERM, "SIGTERM", 6),
        (libc::SIGINT, "SIGINT", 12),
    ]
    .into_iter()
    .enumerate()
    {
        let out = s.path().join(format!("run{k}"));
        let child = crate::support::start_run(
            Path::new(config),
            &out,
            &["--rounds", "1000000"],
            "CP-SGD-F-top50",
            rows,
            64,
        );
        let agents: Vec<u32> = (0..64).filter_map(|i| agent_pid(&out, i)).collect();
        let pid = child.0.as_ref().unwrap().id();
        // SAFETY: signalling the process this test started.
        unsafe { libc::kill(pid as i32, sig) };
        let o = crate::support::finish(child, Duration::from_secs(120));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name} at row {rows}: {err}");
        assert!(err.contains(name), "{err}");
        let sum = summary(&out);
        assert_eq!(sum["partial"], true, "{sum}");
        let e = &sum["experiments"][0];
        assert_eq!(e["status"], "stopped");
        assert!(e["rounds_completed"].as_u64().unwrap() < 1_000_000);
        let trace = std::fs::read_to_string(out.join("CP-SGD-F-top50/trace.csv")).unwrap();
        // every row seen before the signal is kept, whole
        assert!(trace.ends_with('\n') && trace.lines().count() >= rows);
        assert!(agents.iter().all(|&p| !alive(p)), "an agent survived");
        assert_clean(&out);
    }
}

#[test]
fn a_stop_during_a_long_optimum_search_ends_the_run_at_once() {
    // d above the samples: the search for x* runs for many minutes
    let s = Scratch::new("search-stop");
    let cfg = s.write(
        "wide.toml",
        &SHORT
            .replace(
                "samples_per_agent = 20",
                "samples_per_agent = 200\ndim = 10000",
            )
            .replace("k = 2 }", "k = 100 }"),
    );
    let out = s.path().join("out");
    let log = s.path().join("stderr.txt");
    let mut c = cpsgd();
    c.args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--engine", "in-process"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    let child = KillOnDrop(Some(c.spawn().expect("spawn cpsgd")));
    let start = Instant::now();
    let said = || std::fs::read_to_string(&log).unwrap_or_default();
    while !said().contains("searching for x*") {
        assert!(
            start.elapsed() < WATCHDOG,
            "no search announced: {}",
            said()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(said().contains("warning: problem.dim = 10000 is at least the 1200 samples"));
    std::thread::sleep(Duration::from_millis(300));
    let pid = child.0.as_ref().unwrap().id();
    // SAFETY: signalling the process this test started.
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    // the search alone takes many minutes: ending within the watchdog
    // means the stop request reached it
    let o = crate::support::finish(child, Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(1), "{}", said());
    assert!(
        said().contains("interrupted before any experiment started"),
        "{}",
        said()
    );
    assert!(!out.exists(), "an empty run folder was left");
}
