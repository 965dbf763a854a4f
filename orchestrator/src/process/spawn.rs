//! Starting, watching and stopping the agent processes.

use anyhow::{Context as _, Result};
use std::fs::File;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The name agents run under.
pub const AGENT_NAME: &str = "cpsgd-node";

/// The first argument that makes `cpsgd` the agent program where its name
/// cannot be chosen (a command started through a launch prefix).
pub const AGENT_ARG: &str = "node";

/// Whether this process was started as an agent: `cpsgd` carries the agent
/// program too and becomes it when run under the agent's name, or as
/// `cpsgd node …`. Returns the agent's arguments (program name first).
pub fn invoked_as_agent() -> Option<Vec<std::ffi::OsString>> {
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let named = args
        .first()
        .map(PathBuf::from)
        .and_then(|p| p.file_name().map(|n| n == AGENT_NAME))
        .unwrap_or(false);
    if named {
        return Some(args);
    }
    if args.get(1).is_some_and(|a| a == AGENT_ARG) {
        args.remove(1);
        args[0] = AGENT_NAME.into();
        return Some(args);
    }
    None
}

/// The agent program: `--node-bin`, else `cpsgd-node` next to this
/// executable, else this executable itself (run under the agent's name),
/// so `cargo run --bin cpsgd` works without building `cpsgd-node` first.
pub fn node_binary(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = explicit {
        anyhow::ensure!(p.is_file(), "--node-bin {}: no such file", p.display());
        return Ok(p.to_path_buf());
    }
    let exe = std::env::current_exe().context("cannot locate the cpsgd executable")?;
    let p = exe.with_file_name(AGENT_NAME);
    Ok(if p.is_file() { p } else { exe })
}

/// How to start the agents.
#[derive(Debug, Clone)]
pub struct Options {
    /// How agents exchange messages.
    pub transport: node::protocol::TransportKind,
    /// Exchange-only benchmark rounds of this many payload bytes.
    pub bench_payload: Option<usize>,
    /// Tell the person at the terminal how to watch the run with
    /// iceoryx2's tools.
    pub announce: bool,
    /// The hosts agents run on (none: all on this host).
    pub hosts: Option<shared::hosts::Hosts>,
    /// The seed the agents run, when it is not the config's (one of
    /// several seeds of a run).
    pub seed: Option<u64>,
    /// Start no agent: wait on this zenoh endpoint for agents started by
    /// someone else to join (`--external --listen`).
    pub external: Option<String>,
    /// Across hosts, plain TCP instead of mutually authenticated TLS.
    pub insecure: bool,
    /// The orchestrator's stop token (SIGTERM, SIGINT).
    pub stop: crate::stop::StopToken,
}

/// How an agent ended, as the orchestrator learns it.
#[derive(Debug, Clone, Copy)]
pub enum Exit {
    /// A process the orchestrator started exited.
    Process(ExitStatus),
    /// An agent that joined left: its zenoh session closed (its exit
    /// status is its launcher's to know).
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    Left,
}

impl Exit {
    /// Whether the agent is known to have exited with status 0.
    pub fn success(&self) -> bool {
        matches!(self, Exit::Process(s) if s.success())
    }

    /// Whether this ending is normal for an agent that finished: status
    /// 0, or an agent that joined leaving.
    pub fn normal(&self) -> bool {
        match self {
            Exit::Process(s) => s.success(),
            Exit::Left => true,
        }
    }

    /// "exited with status 1", "was killed by SIGKILL", "disappeared".
    pub fn describe(&self) -> String {
        match self {
            Exit::Process(s) => describe(*s),
            Exit::Left => "disappeared (its zenoh session closed)".into(),
        }
    }
}

/// The agents of a run, however they were started: the orchestrator's
/// own processes ([`Agents`]) or agents that joined it.
pub trait Fleet {
    /// The agents that ended since the last call.
    fn poll(&mut self) -> Vec<(usize, Exit)>;
    /// The agents not known to have ended.
    fn running(&self) -> Vec<usize>;
    /// Starts every agent's round 0; `payload(i)` is agent `i`'s start
    /// signal's payload (its neighbours' clocks).
    fn go(&mut self, payload: &dyn Fn(usize) -> Vec<u8>);
    /// Ends the orchestrator's hold: agents that finished may exit, the
    /// others stop.
    fn release(&mut self);
    /// Waits up to `limit` for every agent to end; whether they all did.
    fn wait_all(&mut self, limit: Duration) -> bool;
    /// Stops every agent still running (releases them, then, for its own
    /// processes, signals them); returns once all ended or could not be
    /// made to.
    fn stop(&mut self, grace: Duration);
    /// Who agent `i` is, for a message: "pid 123", "joined from …".
    fn who(&self, i: usize) -> String;
    /// The last `lines` lines of agent `i`'s stderr, when it is known.
    fn stderr_tail(&self, i: usize, lines: usize) -> String;
    /// The pid of the process the orchestrator started for agent `i` (the
    /// agent, or its launch prefix's command); `None` for an agent started
    /// by someone else.
    fn local_pid(&self, i: usize) -> Option<u32>;
}

impl Fleet for Agents {
    fn poll(&mut self) -> Vec<(usize, Exit)> {
        Agents::poll(self)
            .into_iter()
            .map(|(i, s)| (i, Exit::Process(s)))
            .collect()
    }
    fn running(&self) -> Vec<usize> {
        Agents::running(self)
    }
    fn go(&mut self, payload: &dyn Fn(usize) -> Vec<u8>) {
        Agents::go(self, payload)
    }
    fn release(&mut self) {
        Agents::release(self)
    }
    fn wait_all(&mut self, limit: Duration) -> bool {
        Agents::wait_all(self, limit)
    }
    fn stop(&mut self, grace: Duration) {
        Agents::stop(self, grace)
    }
    fn who(&self, i: usize) -> String {
        format!("pid {}", self.pid(i))
    }
    fn stderr_tail(&self, i: usize, lines: usize) -> String {
        Agents::stderr_tail(self, i, lines)
    }
    fn local_pid(&self, i: usize) -> Option<u32> {
        self.children.get(i).map(Child::id)
    }
}

/// What differs between agents' command lines.
#[derive(Debug, Clone, Default)]
pub struct AgentLaunch {
    /// A command that starts a process on the agent's host, put before the
    /// agent program (`ip netns exec NS`, `ssh HOST`); empty: this host.
    pub wrapper: Vec<String>,
    /// Arguments for this agent only (its zenoh endpoints).
    pub args: Vec<String>,
    /// Set when the agent is on another host than the orchestrator.
    pub remote: Option<Remote>,
}

/// An agent on another host: it sends its telemetry over zenoh, and its
/// clock is measured against the orchestrator's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remote {
    /// The host's name in the hosts file.
    pub host: String,
    /// `tcp/ADDRESS:PORT` of the orchestrator's zenoh session.
    pub orchestrator: String,
}

impl AgentLaunch {
    /// The agent's own arguments on its command line.
    pub fn command_args(&self) -> Vec<String> {
        let mut out = self.args.clone();
        out.extend(
            self.remote
                .iter()
                .map(|r| format!("--orchestrator={}", r.orchestrator)),
        );
        out
    }
}

/// The running agents of one run.
#[derive(Debug)]
pub struct Agents {
    children: Vec<Child>,
    stdins: Vec<Option<ChildStdin>>,
    exits: Vec<Option<ExitStatus>>,
    logs: Vec<PathBuf>,
}

impl Agents {
    /// Starts one agent per launch. Each gets its own process group (a
    /// Ctrl-C in the terminal reaches only the orchestrator, which then
    /// stops them in order), a stdin pipe it watches (first `share(i)`,
    /// the framed config and own data of agent `i`; EOF: the orchestrator
    /// is done with it, or gone), and its stderr in `logs/agent-<i>.log`.
    ///
    /// The shares are written on a thread per agent, all at once, within
    /// `limit`: an agent that does not read its stdin (stuck in its
    /// launch prefix, or never started) fails the start instead of
    /// hanging it.
    pub fn spawn(
        bin: &Path,
        share: &dyn Fn(usize) -> Vec<u8>,
        prefix: &str,
        opts: &Options,
        launches: &[AgentLaunch],
        logs: &Path,
        limit: Duration,
    ) -> Result<Self> {
        let n = launches.len();
        std::fs::create_dir_all(logs)
            .with_context(|| format!("cannot create {}", logs.display()))?;
        // who is who, for a person debugging a run (and for the tests)
        let roster = logs.join("agents.txt");
        let mut who = format!("prefix {prefix}\norchestrator {}\n", std::process::id());
        std::fs::write(&roster, &who)
            .with_context(|| format!("cannot write {}", roster.display()))?;
        let mut agents = Self {
            children: Vec::with_capacity(n),
            stdins: Vec::with_capacity(n),
            exits: Vec::with_capacity(n),
            logs: Vec::with_capacity(n),
        };
        for (i, launch) in launches.iter().enumerate() {
            let log = logs.join(format!("agent-{i}.log"));
            let err =
                File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
            let spawned = agent_command(bin, launch, opts, i, prefix)
                .stdin(Stdio::piped())
                .stdout(Stdio::null())
                .stderr(err)
                .process_group(0)
                .spawn();
            let mut child = match spawned {
                Ok(c) => c,
                Err(e) => {
                    agents.stop(Duration::from_secs(1));
                    return Err(e)
                        .with_context(|| format!("cannot start {} for agent {i}", bin.display()));
                }
            };
            agents.stdins.push(child.stdin.take());
            agents.children.push(child);
            agents.exits.push(None);
            agents.logs.push(log);
        }
        for c in &agents.children {
            STARTED
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(c.id());
        }
        let shares: Vec<Vec<u8>> = (0..n).map(share).collect();
        let stdins = std::mem::take(&mut agents.stdins);
        match hand_over(stdins, shares, limit) {
            Ok(s) => agents.stdins = s,
            Err(stuck) => {
                agents.stop(Duration::from_secs(1));
                anyhow::bail!(
                    "agent(s) {stuck:?} did not read their plan from stdin within {limit:?}"
                );
            }
        }
        for (i, c) in agents.children.iter().enumerate() {
            who.push_str(&format!("agent {i} {}\n", c.id()));
            tracing::debug!(agent = i, pid = c.id(), "agent started");
        }
        tracing::info!(
            agents = n,
            program = %bin.display(),
            transport = opts.transport.name(),
            prefix,
            "started the agent processes"
        );
        std::fs::write(&roster, &who)
            .with_context(|| format!("cannot write {}", roster.display()))?;
        Ok(agents)
    }

    /// Polls every agent; returns the newly exited ones.
    pub fn poll(&mut self) -> Vec<(usize, ExitStatus)> {
        let mut out = Vec::new();
        for (i, c) in self.children.iter_mut().enumerate() {
            if self.exits[i].is_none()
                && let Ok(Some(s)) = c.try_wait()
            {
                self.exits[i] = Some(s);
                out.push((i, s));
            }
        }
        out
    }

    /// The agents still running.
    pub fn running(&self) -> Vec<usize> {
        (0..self.exits.len())
            .filter(|&i| self.exits[i].is_none())
            .collect()
    }

    /// Whether every agent has exited.
    pub fn all_exited(&self) -> bool {
        self.exits.iter().all(Option::is_some)
    }

    /// Starts every agent's round 0 (they wait for this once connected),
    /// `payload(i)` in agent `i`'s start signal.
    pub fn go(&mut self, payload: &dyn Fn(usize) -> Vec<u8>) {
        use std::io::Write as _;
        for (i, s) in self.stdins.iter_mut().enumerate() {
            if let Some(s) = s {
                // an agent that is gone is noticed by `poll`
                let _ = s
                    .write_all(&node::protocol::frames::frame(
                        node::protocol::frames::GO,
                        &payload(i),
                    ))
                    .and_then(|()| s.flush());
            }
        }
    }

    /// Releases every agent: closes their stdin.
    pub fn release(&mut self) {
        for s in &mut self.stdins {
            s.take();
        }
    }

    /// Waits up to `limit` for every agent to exit by itself.
    pub fn wait_all(&mut self, limit: Duration) -> bool {
        let start = Instant::now();
        while !self.all_exited() {
            if start.elapsed() > limit {
                return false;
            }
            self.poll();
            std::thread::sleep(Duration::from_millis(2));
        }
        true
    }

    /// Stops every agent still running: SIGTERM, then SIGKILL after
    /// `grace`. Returns once all have exited.
    pub fn stop(&mut self, grace: Duration) {
        self.release();
        self.poll();
        for (i, c) in self.children.iter().enumerate() {
            if self.exits[i].is_none() {
                // SAFETY: sending a signal to our own child process.
                unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
            }
        }
        if !self.wait_all(grace) {
            for (i, c) in self.children.iter_mut().enumerate() {
                if self.exits[i].is_none() {
                    let _ = c.kill();
                }
            }
        }
        for (i, c) in self.children.iter_mut().enumerate() {
            if self.exits[i].is_none()
                && let Ok(s) = c.wait()
            {
                self.exits[i] = Some(s);
            }
        }
    }

    /// Pid of agent `i`.
    pub fn pid(&self, i: usize) -> u32 {
        self.children[i].id()
    }

    /// The last `lines` lines of agent `i`'s stderr.
    pub fn stderr_tail(&self, i: usize, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.logs[i]).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }
}

impl Drop for Agents {
    fn drop(&mut self) {
        if !self.all_exited() {
            self.stop(Duration::from_millis(500));
        }
    }
}

/// Every agent process started and not yet forgotten: what a second
/// Ctrl-C kills before the orchestrator exits.
static STARTED: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());

/// Kills every agent started (each leads its process group, so what its
/// launch prefix started goes too); for a second signal, which exits at
/// once.
/// Returns once they are dead (or after `limit`): the files a killed agent
/// leaves are removable only then, and one still being written to would
/// outlive the cleanup.
pub fn kill_started(limit: Duration) {
    let pids = STARTED.lock().unwrap_or_else(|p| p.into_inner()).clone();
    for &pid in &pids {
        // SAFETY: signals our own children's process groups.
        unsafe { libc::kill(-(pid as libc::pid_t), libc::SIGKILL) };
    }
    let deadline = Instant::now() + limit;
    while pids.iter().any(|&p| alive_not_zombie(p)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Whether `pid` runs (a zombie has exited: only its parent's wait is due).
fn alive_not_zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(") ")
            .is_some_and(|(_, rest)| !rest.starts_with('Z'))
    })
}

/// Forgets the agents started so far (their run ended: their pids may be
/// reused).
pub fn forget_started() {
    STARTED.lock().unwrap_or_else(|p| p.into_inner()).clear();
}

/// Writes `shares[i]` to agent `i`'s stdin, each on a thread of its own,
/// and hands the pipes back once all are written; within `limit`, else
/// the agents whose writes had not finished. A write that failed (the
/// agent is gone) counts as done: `poll` notices the agent.
fn hand_over(
    stdins: Vec<Option<ChildStdin>>,
    shares: Vec<Vec<u8>>,
    limit: Duration,
) -> std::result::Result<Vec<Option<ChildStdin>>, Vec<usize>> {
    use std::io::Write as _;
    let n = stdins.len();
    let (tx, rx) = std::sync::mpsc::channel();
    for (i, (stdin, share)) in stdins.into_iter().zip(shares).enumerate() {
        let tx = tx.clone();
        std::thread::spawn(move || {
            let stdin = stdin.and_then(|mut s| {
                s.write_all(&share)
                    .and_then(|()| s.flush())
                    .ok()
                    .map(|()| s)
            });
            let _ = tx.send((i, stdin));
        });
    }
    let deadline = Instant::now() + limit;
    let mut out: Vec<Option<Option<ChildStdin>>> = (0..n).map(|_| None).collect();
    for _ in 0..n {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok((i, s)) => out[i] = Some(s),
            Err(_) => break,
        }
    }
    let stuck: Vec<usize> = (0..n).filter(|&i| out[i].is_none()).collect();
    if stuck.is_empty() {
        Ok(out.into_iter().flatten().collect())
    } else {
        Err(stuck)
    }
}

/// "exit status 1" or "killed by SIGKILL".
pub fn describe(s: ExitStatus) -> String {
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(sig)) => format!("was killed by {}", signal_name(sig)),
        _ => "ended".to_string(),
    }
}

fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGINT => "SIGINT".into(),
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGABRT => "SIGABRT".into(),
        s => format!("signal {s}"),
    }
}

/// The command that starts agent `i` of run `prefix` through its launch
/// prefix (none: `bin` itself, under the agent's name).
fn agent_command(
    bin: &Path,
    launch: &AgentLaunch,
    opts: &Options,
    i: usize,
    prefix: &str,
) -> Command {
    let mut cmd = match launch.wrapper.split_first() {
        None => {
            let mut c = Command::new(bin);
            // `cpsgd` itself becomes the agent when started under its name
            c.arg0(AGENT_NAME);
            c
        }
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(bin);
            if bin.file_name().is_none_or(|n| n != AGENT_NAME) {
                c.arg(AGENT_ARG);
            }
            c
        }
    };
    // zenoh's thread layout comes with the orchestrator's environment
    // (`zenoh_session::one_runtime_thread`)
    if let Some(b) = opts.bench_payload {
        cmd.arg("--bench-payload").arg(b.to_string());
    }
    if let Some(s) = opts.seed {
        cmd.arg("--seed").arg(s.to_string());
    }
    cmd.arg("--agent")
        .arg(i.to_string())
        .arg("--prefix")
        .arg(prefix)
        .arg("--transport")
        .arg(opts.transport.name())
        .args(launch.command_args());
    cmd
}
