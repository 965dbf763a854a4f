//! What a run lets in and how it ends under attack or misuse: agents of
//! another build, forged or repeated telemetry, an agent that does not
//! read its stdin, a second Ctrl-C, and (in network namespaces) forged
//! telemetry and an agent that trespasses on the others' keys with valid
//! credentials (sessions without credentials: `intruder`). Every wait is
//! bounded.

use crate::netns::TestNet;
use crate::support::{
    Scratch, WATCHDOG, agent_pid, assert_clean, cpsgd, finish, run_prefix, run_with_watchdog,
    stderr, summary,
};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub const RING: &str = "rounds = 200\nseed = 1\n[problem]\nkind = \"logistic-nonconvex\"\nsamples_per_agent = 20\n[graph]\nkind = \"ring\"\nagents = 4\n[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n";

/// `cpsgd run CFG --out OUT -q EXTRA…` with `CPSGD_FAULT=fault` (if any).
fn run(cfg: &Path, out: &Path, extra: &[&str], fault: Option<&str>) -> std::process::Output {
    let mut c = cpsgd();
    c.arg("run")
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .args(extra);
    if let Some(f) = fault {
        c.env("CPSGD_FAULT", f);
    }
    run_with_watchdog(c, WATCHDOG)
}

#[test]
fn an_agent_of_another_build_is_refused_with_exit_2_naming_both() {
    let s = Scratch::new("sec-version");
    let cfg = s.write("ring.toml", RING);
    let out = s.path().join("out");
    let o = run(&cfg, &out, &[], Some("1:0:other-version"));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let ours = format!("cpsgd {}", node::version::VERSION);
    assert!(
        err.contains("agent 1 runs cpsgd 0.0.0 (another build)") && err.contains(&ours),
        "{err}"
    );
    assert_clean(&out);
}

#[test]
fn a_launcher_that_starts_another_build_is_refused_before_any_agent_starts() {
    let s = Scratch::new("sec-probe");
    let cfg = s.write("ring.toml", RING);
    // the probe (`--version`) answers as another build would
    let fake =
        "case \"$*\" in *--version*) echo cpsgd-node 0.0.1 '(old)'; exit 0;; esac; exec \"$@\"";
    let hosts = s.write(
        "hosts.toml",
        &format!(
            "[[host]]\nname = \"old\"\nlaunch = [\"sh\", \"-c\", {fake:?}, \"sh\"]\naddress = \"127.0.0.1\"\nagents = [0, 1, 2, 3]\n"
        ),
    );
    let out = s.path().join("out");
    let o = run(
        &cfg,
        &out,
        &["--hosts", hosts.to_str().unwrap(), "--transport", "zenoh"],
        None,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("host \"old\" runs cpsgd 0.0.1 (old)") && err.contains(node::version::VERSION),
        "{err}"
    );
    assert!(!out.join("logs").exists(), "no agent may start");
}

#[test]
fn a_repeated_ready_fails_the_run_naming_the_agent() {
    let s = Scratch::new("sec-ready");
    let cfg = s.write("ring.toml", RING);
    let out = s.path().join("out");
    let o = run(&cfg, &out, &[], Some("2:0:ready-twice"));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("agent 2") && err.contains("ready twice"),
        "{err}"
    );
    assert_clean(&out);
}

/// A config whose agents read LIBSVM files of about 200 KiB each: more
/// than a pipe holds, so an agent that does not read its stdin blocks
/// the write of its share.
fn wide_data(s: &Scratch) -> PathBuf {
    std::fs::create_dir(s.path().join("data")).unwrap();
    let mut files = Vec::new();
    for a in 0..2 {
        let mut text = String::new();
        for k in 0..4000 {
            text += if (a + k) % 2 == 0 { "+1" } else { "-1" };
            for j in 1..=5 {
                text += &format!(" {j}:{}", ((a * 7 + k * 3 + j) as f64 / 3.0).sin());
            }
            text += "\n";
        }
        s.write(&format!("data/a{a}.svm"), &text);
        files.push(format!("\"data/a{a}.svm\""));
    }
    s.write(
        "wide.toml",
        &format!(
            "rounds = 20\nseed = 1\n[problem]\nkind = \"logistic-nonconvex\"\ndata_files = [{}]\n[graph]\nkind = \"path\"\nagents = 2\n[runtime]\nstartup_timeout_ms = 3000\n[[experiment]]\nname = \"d\"\nalgorithm = \"dsgd\"\ncompressor = {{ kind = \"identity\" }}\neta = 0.05\n",
            files.join(", ")
        ),
    )
}

#[test]
fn an_agent_that_does_not_read_its_stdin_fails_the_start_instead_of_hanging_it() {
    let s = Scratch::new("sec-stdin");
    let cfg = wide_data(&s);
    // answers the probe and the clean-up, but as an agent sleeps without
    // reading its stdin
    let stuck = "case \"$*\" in *--version*|*--remove-run*) exec \"$@\";; esac; exec sleep 600";
    let hosts = s.write(
        "hosts.toml",
        &format!(
            "[[host]]\nname = \"stuck\"\nlaunch = [\"sh\", \"-c\", {stuck:?}, \"sh\"]\naddress = \"127.0.0.1\"\nagents = [0, 1]\n"
        ),
    );
    let out = s.path().join("out");
    let start = Instant::now();
    let o = run(
        &cfg,
        &out,
        &[
            "--hosts",
            hosts.to_str().unwrap(),
            "--transport",
            "zenoh",
            "--insecure",
        ],
        None,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("agent(s) [0, 1] did not read their plan from stdin within 3s"),
        "{err}"
    );
    // a bound far above the 3 s deadline, not a timing: without the
    // deadline the run waits on the pipe until the watchdog
    assert!(start.elapsed() < Duration::from_secs(120), "{err}");
    assert_clean(&out);
}

#[test]
fn a_second_interrupt_exits_at_once_and_leaves_nothing_behind() {
    let s = Scratch::new("sec-sigint");
    let cfg = s.write(
        "long.toml",
        &RING.replace("rounds = 200", "rounds = 100000000\nlog_every = 100"),
    );
    let out = s.path().join("out");
    // bounded wait until rounds are logged and every agent is listed
    let child = crate::support::start_run(&cfg, &out, &[], "cp", 3, 4);
    let pids: Vec<u32> = (0..4).filter_map(|i| agent_pid(&out, i)).collect();
    let pid = child.0.as_ref().unwrap().id() as i32;
    // two different signals: a second SIGINT sent before the first is
    // delivered would merge with it
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: signals the cpsgd process this test started.
        unsafe { libc::kill(pid, sig) };
    }
    let o = finish(child, Duration::from_secs(60));
    let err = stderr(&o);
    // 128 + the signal: the second signal's exit, not the orderly stop
    // the first asks for (exit 1)
    assert!(
        matches!(o.status.code(), Some(130 | 143)),
        "{:?}: {err}",
        o.status
    );
    assert!(err.contains("stopped at once by a second signal"), "{err}");
    for p in pids {
        let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
        assert!(
            stat.is_empty() || stat.contains(") Z "),
            "agent pid {p} still runs"
        );
    }
    assert!(run_prefix(&out).is_some());
    assert_clean(&out);
}

/// `cpsgd run CFG --hosts HOSTS --transport zenoh --out OUT -q EXTRA…` in
/// the orchestrator's namespace, with `CPSGD_FAULT=fault`.
fn run_in(
    net: &TestNet,
    (cfg, hosts, out): (&Path, &Path, &Path),
    extra: &[&str],
    fault: &str,
) -> std::process::Output {
    let extra = [&["--transport", "zenoh"][..], extra].concat();
    let mut c = net.cpsgd_run(cfg, hosts, out, &extra);
    c.env("CPSGD_FAULT", fault);
    run_with_watchdog(c, WATCHDOG)
}

/// [`RING`] across two hosts of a fresh network of `namespaces` hosts
/// (agents 0 and 1 on host 0, 2 and 3 on host 1), with `rounds` in place
/// of its `rounds = 200`, agents from `first_port` on where given.
pub(crate) struct RingAcross {
    pub s: Scratch,
    pub net: TestNet,
    pub cfg: PathBuf,
    pub hosts: PathBuf,
}

impl RingAcross {
    /// `None` where network namespaces cannot be made (see `netns`).
    pub fn new(
        tag: &str,
        namespaces: usize,
        rounds: &str,
        first_port: Option<fn(usize) -> u16>,
    ) -> Option<Self> {
        let net = TestNet::new(tag, namespaces)?;
        let s = Scratch::new(&format!("sec-{tag}"));
        let cfg = s.write("ring.toml", &RING.replace("rounds = 200", rounds));
        let layout = net.hosts_file(&[&[0, 1], &[2, 3]], true, first_port);
        let hosts = s.write("hosts.toml", &layout);
        Some(Self { s, net, cfg, hosts })
    }

    /// The in-process engine's run of the config.
    pub fn reference(&self) -> PathBuf {
        crate::support::in_process_reference(&self.s, &self.cfg, &[])
    }
}

#[test]
fn forged_telemetry_from_another_host_is_refused_naming_the_sender() {
    let Some(RingAcross { s, net, cfg, hosts }) =
        RingAcross::new("forged", 2, "rounds = 200", None)
    else {
        return;
    };
    let out = s.path().join("out");
    let o = run_in(&net, (&cfg, &hosts, &out), &[], "2:0:forged-telemetry");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("agent 2 sent telemetry in the name of agent 3"),
        "{err}"
    );
    assert_eq!(summary(&out)["partial"], true);
    assert_clean(&out);
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}

#[test]
fn an_agent_trespassing_with_valid_credentials_is_refused_by_access_control() {
    // ring 0-1-2-3 over two hosts, zenoh on every edge: agent 2 keeps
    // putting on the others' outboxes (0's for 1, for one) and telemetry,
    // declaring 0's token, subscribing to everything (transport::trespass)
    let Some(ring) = RingAcross::new("trespass", 2, "rounds = 1000\nlog_every = 5", None) else {
        return;
    };
    let reference = ring.reference();
    let RingAcross { s, net, cfg, hosts } = &ring;
    // over TLS the access control drops all of it: the in-process trace
    let out = s.path().join("tls");
    let o = run_in(net, (cfg, hosts, &out), &[], "2:0:trespass");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        crate::support::convergence(&out, "cp") == crate::support::convergence(&reference, "cp"),
        "the trace differs from the in-process engine's"
    );
    assert_clean(&out);
    // without it (--insecure) the same agent breaks the run
    let out = s.path().join("insecure");
    let o = run_in(net, (cfg, hosts, &out), &["--insecure"], "2:0:trespass");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_clean(&out);
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}
