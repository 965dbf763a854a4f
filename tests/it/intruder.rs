//! A zenoh session without the run's credentials, in client mode and in
//! peer mode, on a host of its own next to a run across hosts (network
//! namespaces, see `netns`), dialling every endpoint of the run over plain
//! TCP: it subscribes to everything, watches every liveliness token, asks
//! every queryable, and puts bytes that are no message on the run's keys.
//! Over TLS it gets nothing and changes nothing; with `--insecure` the same
//! session, only watching, hears the run (its messages, tokens or answers:
//! the test would see an intruder that got in).
//!
//! The intruder is this test binary again, started in the intruder's
//! namespace to run [`intruder_session`] alone: a zenoh session of this
//! process would have its sockets in the namespace the test runs in.

use crate::netns::TestNet;
use crate::support::{KillOnDrop, WATCHDOG, assert_clean, finish, run_prefix, stderr};
use std::io::{BufRead as _, Write as _};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait as _;

/// The intruder's orders, in its environment: `MODE ENDPOINT,…` (`client`
/// or `peer`; `watch` after them: it puts nothing).
const ORDERS: &str = "CPSGD_TEST_INTRUDER";

/// The first port of the agents of host `k` (fixed, so the intruder knows
/// where to dial before the run starts).
fn port_of(k: usize) -> u16 {
    40000 + 10 * k as u16
}

/// What an intruder saw, as it prints it when its stdin closes.
#[derive(Debug, Default, PartialEq, Eq)]
struct Seen {
    opened: bool,
    samples: u64,
    tokens: u64,
    replies: u64,
}

impl Seen {
    fn parse(line: &str) -> Option<Self> {
        let mut s = Self::default();
        for word in line.split_once("intruder: ")?.1.split_whitespace() {
            let (k, v) = word.split_once('=')?;
            match k {
                "opened" => s.opened = v == "true",
                "samples" => s.samples = v.parse().ok()?,
                "tokens" => s.tokens = v.parse().ok()?,
                "replies" => s.replies = v.parse().ok()?,
                _ => return None,
            }
        }
        Some(s)
    }
}

/// The intruder started in namespace `ns` with `orders`; it reads the
/// run's prefix from its stdin, then attacks until its stdin closes.
fn start_intruder(ns: &str, orders: &str) -> KillOnDrop {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", ns])
        .arg(std::env::current_exe().expect("this test binary"))
        .args([
            "--exact",
            "intruder::intruder_session",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(ORDERS, orders)
        .env_remove("RUST_LOG")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    KillOnDrop(Some(c.spawn().expect("spawn the intruder")))
}

/// Tells the intruder the run's prefix.
fn tell(intruder: &mut KillOnDrop, prefix: &str) {
    let stdin = intruder.0.as_mut().and_then(|c| c.stdin.as_mut());
    writeln!(stdin.expect("the intruder's stdin"), "{prefix}").expect("write to the intruder");
}

/// Closes the intruder's stdin and reads what it saw.
fn seen(mut intruder: KillOnDrop) -> Seen {
    drop(intruder.0.as_mut().and_then(|c| c.stdin.take()));
    let o = finish(intruder, Duration::from_secs(60));
    let out = String::from_utf8_lossy(&o.stdout);
    out.lines()
        .find_map(Seen::parse)
        .unwrap_or_else(|| panic!("no report from the intruder: {out}\n{}", stderr(&o)))
}

/// The run's prefix, once its roster lists it (bounded wait).
fn wait_for_prefix(out: &Path, run: &mut KillOnDrop) -> String {
    let start = Instant::now();
    loop {
        if let Some(p) = run_prefix(out) {
            return p;
        }
        let child = run.0.as_mut().expect("the run");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it listed its agents"
        );
        assert!(
            start.elapsed() < WATCHDOG,
            "the run never listed its agents"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `cpsgd run` over zenoh in the orchestrator's namespace, started.
fn start_run(net: &TestNet, cfg: &Path, hosts: &Path, out: &Path, extra: &[&str]) -> KillOnDrop {
    let extra = [&["--transport", "zenoh"][..], extra].concat();
    net.start_cpsgd_run(cfg, hosts, out, &extra)
}

/// The agents' endpoints: `per_host[k]` agents on host `k`.
fn endpoints(net: &TestNet, per_host: &[usize]) -> Vec<String> {
    per_host
        .iter()
        .enumerate()
        .flat_map(|(k, &n)| {
            (0..n).map(move |a| format!("tcp/{}:{}", net.address(k), port_of(k) + a as u16))
        })
        .collect()
}

#[test]
fn sessions_without_credentials_in_client_and_peer_mode_get_nothing_and_change_nothing() {
    // hosts 0 and 1 run the agents, host 2 is the intruders'
    let ring = "rounds = 3000\nlog_every = 10";
    let Some(ring) = crate::security::RingAcross::new("intruder", 3, ring, Some(port_of)) else {
        return;
    };
    let reference = ring.reference();
    let crate::security::RingAcross { s, net, cfg, hosts } = &ring;
    let dial = endpoints(net, &[2, 2]).join(",");
    for (tls, extra, watch) in [(true, &[][..], ""), (false, &["--insecure"][..], " watch")] {
        let out = s.path().join(if tls { "tls" } else { "insecure" });
        let intruders: Vec<KillOnDrop> = ["client", "peer"]
            .iter()
            .map(|mode| start_intruder(&net.hosts[2], &format!("{mode} {dial}{watch}")))
            .collect();
        let mut run = start_run(net, cfg, hosts, &out, extra);
        let prefix = wait_for_prefix(&out, &mut run);
        let mut intruders = intruders;
        for i in &mut intruders {
            tell(i, &prefix);
        }
        let o = finish(run, WATCHDOG);
        let seen: Vec<Seen> = intruders.into_iter().map(seen).collect();
        if tls {
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(
                crate::support::convergence(&out, "cp")
                    == crate::support::convergence(&reference, "cp"),
                "the trace differs from the in-process engine's"
            );
            // refused at the handshake: a client gets no session at all, a
            // peer's session (which needs no link to open) hears nothing
            let nothing = |opened| Seen {
                opened,
                ..Seen::default()
            };
            assert_eq!(seen, vec![nothing(false), nothing(true)]);
        } else {
            // only that it got in (it hears the run: samples, tokens or
            // answers); how the run fares with a stranger subscribed to
            // everything is not this test's question
            for (mode, w) in ["client", "peer"].iter().zip(&seen) {
                let heard = w.samples + w.tokens + w.replies;
                assert!(w.opened && heard > 0, "{mode}: {w:?}");
            }
        }
        assert_clean(&out);
    }
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}

/// The intruder's own zenoh config: `mode`, dialling `endpoints`, plain
/// TCP, no scouting, and for ever (a client's open waits for its link).
fn intruder_config(mode: &str, endpoints: &[&str]) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let quoted: Vec<String> = endpoints.iter().map(|e| format!("{e:?}")).collect();
    for (key, value) in [
        ("mode", format!("{mode:?}")),
        ("connect/endpoints", format!("[{}]", quoted.join(","))),
        ("listen/endpoints", "[]".to_string()),
        ("connect/timeout_ms", "-1".to_string()),
        ("connect/exit_on_failure", "false".to_string()),
        (
            "connect/retry",
            "{period_init_ms:50,period_max_ms:200,period_increase_factor:2}".to_string(),
        ),
        ("scouting/multicast/enabled", "false".to_string()),
        ("scouting/gossip/enabled", "false".to_string()),
        ("transport/shared_memory/enabled", "false".to_string()),
    ] {
        c.insert_json5(key, &value)
            .unwrap_or_else(|e| panic!("{key}: {e}"));
    }
    c
}

/// What the intruder counts, shared with zenoh's callbacks.
#[derive(Default)]
struct Counts {
    opened: AtomicBool,
    samples: AtomicU64,
    tokens: AtomicU64,
    replies: AtomicU64,
}

/// The intruder's work on an open `session`: watch everything, then, once
/// it knows the run's prefix, (unless `watch`) put forged bytes on the
/// run's keys every 20 ms, and ask every queryable, until `done`.
fn intrude(
    session: &zenoh::Session,
    prefix: &std::sync::mpsc::Receiver<String>,
    watch: bool,
    counts: &Arc<Counts>,
    done: &AtomicBool,
) {
    let c = counts.clone();
    let _all = session
        .declare_subscriber("**")
        // not its own puts, which a session's subscribers get too
        .allowed_origin(zenoh::sample::Locality::Remote)
        .callback(move |_| {
            c.samples.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .expect("subscribe");
    let c = counts.clone();
    let _alive = session
        .liveliness()
        .declare_subscriber("**")
        .history(true)
        .callback(move |_| {
            c.tokens.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .expect("watch liveliness");
    let Ok(prefix) = prefix.recv() else {
        return;
    };
    let forged = [0xA5u8; 64];
    let keys = ["a0/to/a1", "a1/to/a0", "t/a0", "t/a2", "control/a0"];
    while !done.load(Ordering::Relaxed) {
        if !watch {
            for k in keys {
                let _ = session
                    .put(format!("cpsgd/{prefix}/{k}"), forged.to_vec())
                    .wait();
            }
        }
        let c = counts.clone();
        let _ = session
            .get("cpsgd/**")
            .callback(move |_| {
                c.replies.fetch_add(1, Ordering::Relaxed);
            })
            .wait();
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The intruder process of the test above (started by it, in the
/// intruder's namespace, with [`ORDERS`]; never on its own): it dials at
/// once, reads the run's prefix from its first line of stdin, and reports
/// when its stdin closes.
#[test]
#[ignore = "the intruder of the namespace test, started by it"]
fn intruder_session() {
    let orders = std::env::var(ORDERS).expect("started by the intruder test, with its orders");
    let words: Vec<&str> = orders.split_whitespace().collect();
    let (mode, endpoints) = (words[0], words[1].split(',').collect::<Vec<_>>());
    let watch = words.get(2) == Some(&"watch");
    let config = intruder_config(mode, &endpoints);
    let counts = Arc::new(Counts::default());
    let done = Arc::new(AtomicBool::new(false));
    let (tell_prefix, prefix) = std::sync::mpsc::channel();
    {
        let (counts, done) = (counts.clone(), done.clone());
        // a client's open returns only once it has a link: never, when refused
        std::thread::spawn(move || {
            if let Ok(session) = zenoh::open(config).wait() {
                counts.opened.store(true, Ordering::Relaxed);
                intrude(&session, &prefix, watch, &counts, &done);
            }
        });
    }
    let mut stdin = std::io::stdin().lock();
    let mut line = String::new();
    stdin.read_line(&mut line).expect("the run's prefix");
    let _ = tell_prefix.send(line.trim().to_string());
    // until the test closes stdin
    let _ = std::io::copy(&mut stdin, &mut std::io::sink());
    done.store(true, Ordering::Relaxed);
    // a line of its own: libtest has written the test's name
    println!(
        "\nintruder: opened={} samples={} tokens={} replies={}",
        counts.opened.load(Ordering::Relaxed),
        counts.samples.load(Ordering::Relaxed),
        counts.tokens.load(Ordering::Relaxed),
        counts.replies.load(Ordering::Relaxed)
    );
    std::io::stdout().flush().expect("flush");
    // a client still waiting for its link would hold the process
    std::process::exit(0);
}
