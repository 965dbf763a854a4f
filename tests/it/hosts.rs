//! Agents on several hosts: throw-away network namespaces stand for the
//! hosts (see `netns`), agents start through `ip netns exec`, and zenoh
//! carries what crosses hosts. zenoh is built without shared memory, so
//! nothing bypasses the veth links even though the namespaces share
//! /dev/shm.

use crate::netns::TestNet;
use crate::support::{
    Scratch, assert_clean, convergence, cpsgd_bin, in_process_reference, run_cpsgd,
    run_with_watchdog, stderr, summary,
};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A hosts file placing `agents[k]` on host `k` of `net`.
pub(crate) fn hosts_file(net: &TestNet, agents: &[&[usize]], orchestrator: bool) -> String {
    net.hosts_file(agents, orchestrator, None)
}

/// `cpsgd run CFG --hosts HOSTS --out OUT -q EXTRA…` in the orchestrator's
/// namespace.
pub(crate) fn run_in(
    net: &TestNet,
    cfg: &Path,
    hosts: &Path,
    out: &Path,
    extra: &[&str],
) -> std::process::Output {
    run_with_watchdog(
        net.cpsgd_run(cfg, hosts, out, extra),
        crate::support::WATCHDOG,
    )
}

/// Every experiment's trace, in every column but the measured time.
fn assert_same_convergence(a: &Path, b: &Path) {
    for e in summary(a)["experiments"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        let (ta, tb) = (convergence(a, name), convergence(b, name));
        assert!(ta.len() > 100, "{name}: empty trace");
        assert!(
            ta == tb,
            "{name}: traces differ between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// Every one of `n` agents has a clock offset in the summary, with a
/// positive uncertainty; the namespaces share the machine's clock, so the
/// true offset, 0, must lie within it.
pub fn assert_clocks_measured(out: &Path, n: usize) {
    let s = summary(out);
    let clocks = s["clock_offsets"].as_array().expect("clock_offsets");
    let agents: Vec<u64> = clocks
        .iter()
        .map(|c| c["agent"].as_u64().unwrap())
        .collect();
    assert_eq!(agents, (0..n as u64).collect::<Vec<_>>(), "{clocks:?}");
    for c in clocks {
        let u = c["uncertainty_ns"].as_u64().expect("uncertainty_ns");
        let o = c["offset_ns"].as_i64().expect("offset_ns");
        assert!(u > 0, "{c}");
        assert!(o.unsigned_abs() <= u, "one clock, yet {c}");
    }
}

#[test]
fn the_paper_config_over_three_hosts_matches_the_in_process_engine() {
    let Some(net) = TestNet::new("paper", 3) else {
        return;
    };
    let s = Scratch::new("hosts-paper");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper.toml");
    let cfg = s.write("paper.toml", &std::fs::read_to_string(paper).unwrap());
    let reference = in_process_reference(&s, &cfg, &["--rounds", "400"]);
    let layout: &[&[usize]] = &[&[0, 1], &[2, 3], &[4, 5]];
    // zenoh on every edge, the orchestrator's address given; auto (zenoh
    // only across hosts), the orchestrator's address found by route
    for (transport, given) in [("zenoh", true), ("auto", false)] {
        let hosts = s.write(
            &format!("hosts-{transport}.toml"),
            &hosts_file(&net, layout, given),
        );
        let out = s.path().join(transport);
        let o = run_in(
            &net,
            &cfg,
            &hosts,
            &out,
            &["--transport", transport, "--rounds", "400"],
        );
        assert!(o.status.success(), "{transport}: {}", stderr(&o));
        assert_same_convergence(&out, &reference);
        assert_eq!(summary(&out)["transport"], transport);
        assert_clocks_measured(&out, 6);
        assert_clean(&out);
        assert!(
            net.pids().is_empty(),
            "{transport}: processes left: {:?}",
            net.pids()
        );
    }
    let names = net.names();
    drop(net);
    assert!(!TestNet::exists(&names), "namespaces left behind");
}

#[test]
fn a_changing_graph_across_hosts_matches_the_in_process_engine() {
    // ring 0-…-4 over two hosts: with auto, agents 0, 2, 3 and 4 reach one
    // neighbour over iceoryx2 and one over zenoh, so a message for one
    // neighbour alone (a split edge) must go to one side only
    let Some(net) = TestNet::new("changing", 2) else {
        return;
    };
    let s = Scratch::new("hosts-changing");
    let outage = "[[dynamics.link_down]]\nbetween = [2, 3]\nrounds = [4, 12]\n\n\
                  [[dynamics.link_down]]\nbetween = [0, 1]\nrounds = [3, 30]\nevery = 4\n";
    let graph = "kind = \"ring\"\nagents = 5\ntime_varying = { edge_probability = 0.7 }";
    let cfg = s.write("ring.toml", &crate::dynamics::config(graph, outage, 30));
    let reference = in_process_reference(&s, &cfg, &[]);
    let hosts = s.write(
        "hosts.toml",
        &hosts_file(&net, &[&[0, 1, 2], &[3, 4]], false),
    );
    let out = s.path().join("auto");
    let o = run_in(&net, &cfg, &hosts, &out, &["--transport", "auto"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_convergence(&out, &reference);
    assert_clean(&out);
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}

#[test]
fn an_agent_killed_on_another_host_fails_the_run_naming_it() {
    let Some(net) = TestNet::new("kill", 2) else {
        return;
    };
    let s = Scratch::new("hosts-kill");
    let cfg = s.write(
        "long.toml",
        "rounds = 10000000\nseed = 1\nlog_every = 500\n[problem]\nkind = \"logistic-nonconvex\"\nsamples_per_agent = 20\n[graph]\nkind = \"ring\"\nagents = 4\n[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n",
    );
    let hosts = s.write("hosts.toml", &hosts_file(&net, &[&[0, 1], &[2, 3]], true));
    let out = s.path().join("out");
    let child = net.start_cpsgd_run(&cfg, &hosts, &out, &["--transport", "auto"]);
    // bounded wait until rounds are logged
    let trace = out.join("cp/trace.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&trace).map_or(0, |t| t.lines().count()) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let victim = crate::support::agent_pid(&out, 2).expect("agent 2 listed");
    // SAFETY: killing a process this test started (through cpsgd).
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let o = crate::support::finish(child, Duration::from_secs(120));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("agent 2") && first.contains("SIGKILL"),
        "{err}"
    );
    assert_eq!(summary(&out)["partial"], true);
    assert_clean(&out);
    assert!(net.pids().is_empty(), "processes left: {:?}", net.pids());
}

#[test]
fn a_rate_limited_link_takes_at_least_the_serialisation_time() {
    let Some(net) = TestNet::new("tbf", 2) else {
        return;
    };
    for k in 0..2 {
        net.limit_rate(k, "100mbit");
    }
    let s = Scratch::new("hosts-tbf");
    let (d, rounds) = (100_000u64, 12u64);
    let cfg = s.write(
        "wide.toml",
        &format!(
            "rounds = {rounds}\nseed = 1\nlog_every = {rounds}\n[problem]\nkind = \"quadratic\"\ndim = {d}\n[graph]\nkind = \"path\"\nagents = 2\n[[experiment]]\nname = \"id\"\nalgorithm = \"dsgd\"\ncompressor = {{ kind = \"identity\" }}\neta = 0.1\n"
        ),
    );
    let hosts = s.write("hosts.toml", &hosts_file(&net, &[&[0], &[1]], true));
    let out = s.path().join("out");
    let o = run_in(&net, &cfg, &hosts, &out, &["--transport", "zenoh"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = &summary(&out)["experiments"][0];
    let message = e["message_bytes"].as_u64().unwrap();
    assert_eq!(message, 40 + 4 * d);
    // each host sends `rounds` messages through a 100 Mbit/s bucket of
    // 64 KiB: a lower bound on the time (TCP and IP headers only add)
    let bound = ((rounds * message) as f64 - 65536.0) * 8.0 / 1e8;
    let wall = e["wall_seconds"].as_f64().unwrap();
    assert!(
        wall >= bound,
        "{rounds} rounds of {message} B took {wall} s, below {bound} s"
    );
    assert_clean(&out);
}

#[test]
fn bad_hosts_files_are_refused_with_one_line() {
    let s = Scratch::new("hosts-bad");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper.toml");
    let cfg = paper.to_str().unwrap();
    let host = |launch: &str, agents: &str| {
        format!(
            "[[host]]\nname = \"a\"\nlaunch = {launch}\naddress = \"127.0.0.1\"\nagents = {agents}\n"
        )
    };
    let two = |a: &str, b: &str| {
        format!(
            "{}{}",
            host("[]", a),
            host("[]", b).replace("\"a\"", "\"b\"")
        )
    };
    // exit 2, nothing run: unknown agent, an agent on two hosts, one on none
    for (text, expect) in [
        (
            host("[]", "[0, 1, 2, 3, 4, 5, 6]"),
            "host[0].agents: agent 6 does not exist",
        ),
        (
            two("[0, 1, 2]", "[2, 3, 4, 5]"),
            "host[1].agents: agent 2 is also on host \"a\"",
        ),
        (host("[]", "[0, 1, 2, 3, 4]"), "agent(s) [5] are on no host"),
    ] {
        let f = s.write("bad.toml", &text);
        let out = s.path().join("never");
        let o = run_cpsgd(&[
            "run",
            cfg,
            "--hosts",
            f.to_str().unwrap(),
            "--transport",
            "zenoh",
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with("error: hosts ") && err.contains(expect),
            "{err}"
        );
        assert!(!out.exists(), "nothing may be created for a bad hosts file");
    }
    // a launch prefix that fails: exit 1 before any agent starts
    for (launch, expect) in [
        ("[\"false\"]", "exited with status 1"),
        ("[\"/no/such/launcher\"]", "cannot run"),
    ] {
        let f = s.write("launch.toml", &host(launch, "[0, 1, 2, 3, 4, 5]"));
        let out = s.path().join("launch");
        let o = run_cpsgd(&[
            "run",
            cfg,
            "--hosts",
            f.to_str().unwrap(),
            "--transport",
            "zenoh",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("host \"a\": cannot start") && err.contains(expect),
            "{err}"
        );
        assert!(!out.join("logs").exists(), "no agent may start");
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// Whether this process may give a child a mount namespace of its own
/// (root, or a kernel that lets it).
fn can_unshare_mounts() -> bool {
    std::process::Command::new("unshare")
        .args(["--mount", "true"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn agents_read_no_data_file_only_what_the_orchestrator_sends() {
    if !can_unshare_mounts() {
        assert!(
            std::env::var_os("CI").is_none(),
            "cannot create a mount namespace, and CI is set"
        );
        eprintln!("skipped: cannot create a mount namespace here");
        return;
    }
    // LIBSVM files and x0 rows with values whose shortest decimal form is
    // long; every agent starts with an empty tmpfs over their folder, so
    // an agent that opened any data file (its own or another's) fails
    let s = Scratch::new("own-data");
    let (n, d, m) = (4, 5, 12);
    std::fs::create_dir(s.path().join("data")).unwrap();
    let mut files = Vec::new();
    let mut x0 = String::new();
    for a in 0..n {
        let mut text = String::new();
        for k in 0..m {
            let label = if (a + k) % 3 == 0 { "-1" } else { "+1" };
            text += label;
            for j in 0..d {
                if (a + 2 * k + j) % 4 != 0 {
                    let v = ((a * 7 + k * 3 + j) as f64 / 3.0).sin() * 1.7e-1;
                    text += &format!(" {}:{v}", j + 1);
                }
            }
            text += "\n";
        }
        files.push(format!("\"data/a{a}.svm\""));
        s.write(&format!("data/a{a}.svm"), &text);
        let row: Vec<String> = (0..d)
            .map(|j| format!("{}", ((a + j) as f64 / 7.0).cos()))
            .collect();
        x0 += &(row.join(",") + "\n");
    }
    s.write("data/x0.csv", &x0);
    let cfg = s.write(
        "own.toml",
        &format!(
            "rounds = 40\nseed = 3\n[problem]\nkind = \"logistic-nonconvex\"\n\
             data_files = [{}]\nx0_file = \"data/x0.csv\"\n[graph]\nkind = \"ring\"\nagents = {n}\n\
             [[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = {{ kind = \"top-k\", k = 2 }}\n\
             gamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n",
            files.join(", ")
        ),
    );
    let reference = in_process_reference(&s, &cfg, &[]);
    let data = s.path().join("data");
    let hide = "mount -t tmpfs cpsgd-hidden \"$0\" && exec \"$@\"";
    let hosts = s.write(
        "hosts.toml",
        &format!(
            "[[host]]\nname = \"hidden\"\nlaunch = [\"unshare\", \"--mount\", \"sh\", \"-c\", {hide:?}, {:?}]\n\
             address = \"127.0.0.1\"\nagents = [0, 1, 2, 3]\n",
            data.to_str().unwrap()
        ),
    );
    let out = s.path().join("processes");
    let mut c = std::process::Command::new(cpsgd_bin());
    c.args(["run"])
        .arg(&cfg)
        .arg("--hosts")
        .arg(&hosts)
        .args(["--transport", "zenoh", "-q", "--out"])
        .arg(&out)
        .env_remove("RUST_LOG")
        .stdin(Stdio::null());
    let o = run_with_watchdog(c, crate::support::WATCHDOG);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_convergence(&out, &reference);
    assert_clean(&out);
}
