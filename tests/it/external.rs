//! Agents started by someone else, as `srun` or `mpirun` would: the test
//! starts `cpsgd run --external --listen …`, which starts no agent, and
//! the `cpsgd-node --join …` processes itself, each with its index in
//! `SLURM_PROCID` and no stdin.

use crate::support::{
    KillOnDrop, Scratch, assert_clean, bin_dir, convergence, finish, in_process_reference, stderr,
    summary,
};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A port free on the loopback now (the orchestrator listens there next).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind a port");
    l.local_addr().expect("a bound address").port()
}

/// `cpsgd run CFG --transport zenoh --external --listen ENDPOINT`.
pub(crate) fn orchestrator(cfg: &Path, endpoint: &str, out: &Path, extra: &[&str]) -> KillOnDrop {
    let listen = ["--transport", "zenoh", "--external", "--listen", endpoint];
    crate::support::spawn_run(cfg, out, &[&listen[..], extra].concat())
}

/// The `NAME=value` lines of `OUT/join.env`, once the orchestrator has
/// written it (bounded wait): what a launcher passes to every agent.
pub fn join_env(out: &Path) -> Vec<(String, String)> {
    let file = out.join("join.env");
    let start = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(&file)
            && text.ends_with('\n')
            && text.contains("CPSGD_TLS_KEY_")
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(&file).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600, "join.env must be owner-only");
            return text
                .lines()
                .filter_map(|l| l.split_once('='))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no join.env in {}",
            out.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `cpsgd-node --join ENDPOINT` as the launcher's rank `rank`, with the
/// environment `env` (a run's join.env; none: no credentials).
fn agent(endpoint: &str, rank: usize, env: &[(String, String)]) -> KillOnDrop {
    let mut c = Command::new(bin_dir().join("cpsgd-node"));
    c.args(["--join", endpoint])
        .envs(env.iter().map(|(k, v)| (k, v)))
        .env_remove("OMPI_COMM_WORLD_RANK")
        .env_remove("RUST_LOG")
        .env("SLURM_PROCID", rank.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    KillOnDrop(Some(c.spawn().expect("spawn cpsgd-node")))
}

/// Waits (bounded) for every agent to exit; their exit codes.
fn exits(agents: Vec<KillOnDrop>) -> Vec<Option<i32>> {
    agents
        .into_iter()
        .map(|a| finish(a, Duration::from_secs(120)).status.code())
        .collect()
}

#[test]
fn agents_started_by_a_launcher_match_the_in_process_engine() {
    let s = Scratch::new("external-paper");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper.toml");
    let cfg = s.write("paper.toml", &std::fs::read_to_string(paper).unwrap());
    let reference = in_process_reference(&s, &cfg, &["--rounds", "200"]);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = s.path().join("external");
    let run = orchestrator(&cfg, &endpoint, &out, &["--rounds", "200"]);
    let env = join_env(&out);
    // an intruder without the run's credentials asks first for agent 0:
    // refused at the handshake, it gets nothing and takes no place
    let intruder = agent(&endpoint, 0, &[]);
    // an index the run does not have has no credentials: bad usage, at once
    let o = finish(agent(&endpoint, 6, &env), Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("CPSGD_TLS_CERT_6"), "{}", stderr(&o));
    let agents: Vec<KillOnDrop> = (0..6).map(|i| agent(&endpoint, i, &env)).collect();
    let o = finish(run, crate::support::WATCHDOG);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(exits(agents), vec![Some(0); 6]);
    // still waiting to be let in, the run over: it got nothing
    let mut intruder = intruder;
    let child = intruder.0.as_mut().expect("the intruder");
    assert!(
        child.try_wait().unwrap().is_none(),
        "the intruder was answered: {}",
        stderr(&finish(intruder, Duration::from_secs(10)))
    );
    let experiments = summary(&out)["experiments"].as_array().unwrap().clone();
    assert_eq!(experiments.len(), 6);
    for e in &experiments {
        let name = e["name"].as_str().unwrap();
        let got = convergence(&out, name);
        assert!(got.lines().count() > 50, "{name}: empty trace");
        assert!(
            got == convergence(&reference, name),
            "{name}: traces differ"
        );
    }
    assert_eq!(summary(&out)["transport"], "zenoh");
    crate::hosts::assert_clocks_measured(&out, 6);
    assert_clean(&out);
}

#[test]
fn an_agent_that_joined_and_is_killed_fails_the_run_naming_it() {
    let s = Scratch::new("external-kill");
    let cfg = s.write(
        "long.toml",
        "rounds = 10000000\nseed = 1\nlog_every = 500\n[problem]\nkind = \"logistic-nonconvex\"\nsamples_per_agent = 20\n[graph]\nkind = \"ring\"\nagents = 4\n[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n",
    );
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = s.path().join("out");
    let run = orchestrator(&cfg, &endpoint, &out, &[]);
    let env = join_env(&out);
    let mut agents: Vec<KillOnDrop> = (0..4).map(|i| agent(&endpoint, i, &env)).collect();
    let trace = out.join("cp/trace.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&trace).map_or(0, |t| t.lines().count()) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let victim = agents[2].0.as_mut().expect("agent 2");
    victim.kill().expect("kill agent 2");
    let o = finish(run, Duration::from_secs(120));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("agent 2") && first.contains("disappeared"),
        "{err}"
    );
    assert_eq!(summary(&out)["partial"], true);
    // the orchestrator told the others to stop: every one exits by itself
    let codes = exits(agents);
    for (i, c) in codes.iter().enumerate().filter(|(i, _)| *i != 2) {
        assert_eq!(*c, Some(1), "agent {i} did not stop as told: {codes:?}");
    }
    assert_clean(&out);
}

#[test]
fn a_run_that_no_agent_joined_still_writes_its_summary() {
    let s = Scratch::new("external-nobody");
    let cfg = s.write(
        "short.toml",
        "rounds = 10\nseed = 1\n[problem]\nkind = \"logistic-nonconvex\"\nsamples_per_agent = 20\n[graph]\nkind = \"ring\"\nagents = 3\n[runtime]\nstartup_timeout_ms = 1500\n[[experiment]]\nname = \"cp\"\nalgorithm = \"cp-sgd\"\ncompressor = { kind = \"top-k\", k = 2 }\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n",
    );
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = s.path().join("out");
    let o = finish(
        orchestrator(&cfg, &endpoint, &out, &[]),
        Duration::from_secs(120),
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let sum = summary(&out);
    assert_eq!(sum["status"], "failed", "{sum}");
    let reason = sum["reason"].as_str().expect("a reason");
    assert!(reason.contains("never joined"), "{reason}");
    assert_eq!(sum["experiments"].as_array().map(Vec::len), Some(0));
    assert_eq!(sum["engine"], "processes");
    assert!(sum["f_star"].is_number(), "{sum}");
}
