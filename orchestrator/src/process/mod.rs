//! The process engine: one `cpsgd-node` per agent over iceoryx2, supervised
//! by the orchestrator, which rebuilds the traces from telemetry and writes
//! the latency histograms.

#[cfg(all(test, feature = "zenoh"))]
mod access_tests;
mod assemble;
pub mod cpu;
#[cfg(feature = "zenoh")]
mod external;
pub mod latency;
pub mod layout;
#[cfg(feature = "zenoh")]
pub mod pki;
pub mod spawn;

use crate::summary::{self, ExperimentSummary, Latency, Percentiles, experiment_summary};
use anyhow::{Context as _, Result, anyhow};
use assemble::Assembly;
use hdrhistogram::Histogram;
use latency::write_hlog;
use node::protocol::{Credentials, Hub, Listen, Session, cleanup, frames, observer};
use shared::engine::Instance;
use shared::telemetry::{AgentStats, Decoder, Event, Head, PHASES, RunShape, Status, histogram};
use spawn::{Agents, Exit, Fleet};
use std::io::IsTerminal as _;
use std::path::Path;
use std::time::{Duration, Instant};

/// What a run of the process engine produced.
#[derive(Debug)]
pub struct Outcome {
    /// One entry per experiment, in config order.
    pub experiments: Vec<ExperimentSummary>,
    /// Set when the run stopped before every experiment finished.
    pub partial: Option<String>,
    /// Set when the run failed (an agent died or broke the protocol).
    pub failure: Option<anyhow::Error>,
    /// Files the cleanup removed by hand that a run that ends normally
    /// does not leave (normally none: they are what dead agents left).
    pub leftovers: Vec<std::path::PathBuf>,
    /// The clocks of the agents on other hosts, measured at the start.
    pub clocks: Vec<summary::AgentClock>,
    /// Per experiment, in config order: the CPU its rounds cost (`None`:
    /// the experiment did not finish on every agent).
    pub cpu: Vec<Option<cpu::CpuUse>>,
}

/// Runs every experiment of `inst` on agent processes.
pub fn run(
    inst: &Instance,
    layout: &crate::output::Layout,
    node_bin: &Path,
    opts: &spawn::Options,
    bars: &crate::progress::Bars,
) -> Result<Outcome> {
    let prefix = node::protocol::new_prefix(std::process::id());
    // a second Ctrl-C exits at once, yet leaves no agent and no file
    opts.stop.on_second({
        let prefix = prefix.clone();
        move || {
            spawn::kill_started(Duration::from_secs(2));
            cleanup::remove_run_before_exit(&prefix);
        }
    });
    let outcome = run_prefix(inst, layout, node_bin, opts, bars, &prefix);
    opts.stop.clear_second();
    spawn::forget_started();
    outcome
}

fn run_prefix(
    inst: &Instance,
    layout: &crate::output::Layout,
    node_bin: &Path,
    opts: &spawn::Options,
    bars: &crate::progress::Bars,
    prefix: &str,
) -> Result<Outcome> {
    let prefix = prefix.to_string();
    let n = inst.plan.agents();
    let watch = write_observer_config(&layout.root, &prefix)?;
    if opts.announce && std::io::stderr().is_terminal() {
        eprintln!(
            "watch it with iceoryx2's tools: cd {} && iox2 service list",
            watch.display()
        );
    }
    // agents that join need no layout: they say where they listen
    let lay = match &opts.external {
        Some(_) => layout::Layout {
            launches: Vec::new(),
            orchestrator: None,
        },
        None => layout::layout(&inst.plan.graph, opts.transport, opts.hosts.as_ref())?,
    };
    if let Some(h) = &opts.hosts {
        let limit = Duration::from_millis(inst.plan.config.runtime.startup_timeout_ms);
        layout::probe(h, node_bin, limit)?;
    }
    let crosses_hosts = opts.external.is_some() || lay.orchestrator.is_some();
    let security = Security::of_run(&prefix, n, crosses_hosts && !opts.insecure)?;
    if crosses_hosts && opts.insecure {
        eprintln!(
            "warning: --insecure: zenoh runs over plain TCP; anyone who reaches its endpoints can join the run, read it and write into it"
        );
    }
    #[cfg(feature = "zenoh")]
    if let (Some(listen), Some(_)) = (&opts.external, &security.orchestrator) {
        write_join_env(&layout.root, listen, &security.agents)?;
    }
    // agents on other hosts, or that join, send their telemetry over
    // zenoh
    let listen = opts
        .external
        .as_ref()
        .or(lay.orchestrator.as_ref())
        .map(|endpoint| Listen {
            endpoint,
            tls: security.orchestrator.as_ref(),
        });
    let result = {
        let mut hub =
            Hub::open(&prefix, (n, inst.plan.problem.dim), listen).map_err(|e| anyhow!("{e}"))?;
        let run = Run {
            inst,
            layout,
            node_bin,
            prefix: &prefix,
            opts,
        };
        supervise(&run, &lay.launches, &mut hub, bars, &security.agents)
    };
    if let Some(h) = &opts.hosts {
        layout::clean_remote(h, node_bin, &prefix);
    }
    let leftovers = cleanup::remove_run(&prefix)
        .into_iter()
        .filter(|f| !cleanup::left_by_design(f, &prefix))
        .collect();
    let mut outcome = result?;
    outcome.leftovers = leftovers;
    Ok(outcome)
}

/// The credentials of a run's zenoh sessions: none on plain TCP.
struct Security {
    orchestrator: Option<Credentials>,
    /// One per agent (none on plain TCP).
    agents: Vec<Credentials>,
}

impl Security {
    /// A private authority for run `prefix` and the credentials of its
    /// `n` agents and its orchestrator, when `tls`.
    fn of_run(prefix: &str, n: usize, tls: bool) -> Result<Self> {
        if !tls {
            return Ok(Self {
                orchestrator: None,
                agents: Vec::new(),
            });
        }
        Self::issued(prefix, n)
    }

    /// A private authority for run `prefix` and the credentials of its
    /// `n` agents and its orchestrator.
    #[cfg(feature = "zenoh")]
    fn issued(prefix: &str, n: usize) -> Result<Self> {
        let ca = pki::RunCa::new(prefix)?;
        Ok(Self {
            orchestrator: Some(ca.issue(pki::ORCHESTRATOR)?),
            agents: (0..n)
                .map(|i| ca.issue(&pki::agent_name(i)))
                .collect::<Result<_>>()?,
        })
    }

    /// Without zenoh nothing crosses hosts: what would is refused with the
    /// command line (`features`), and here again.
    #[cfg(not(feature = "zenoh"))]
    fn issued(_prefix: &str, _n: usize) -> Result<Self> {
        anyhow::bail!(node::build::zenoh_left_out("agents on other hosts"))
    }
}

/// The name of the file agents that join take their credentials from.
#[cfg(feature = "zenoh")]
pub const JOIN_ENV: &str = "join.env";

/// Writes `DIR/join.env`, owner-only: the endpoint to join and the
/// credentials of every agent, as `NAME=value` lines for the agents'
/// environment.
#[cfg(feature = "zenoh")]
fn write_join_env(dir: &Path, listen: &str, agents: &[Credentials]) -> Result<()> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let path = dir.join(JOIN_ENV);
    // the endpoint to join, unless it is every address of this host
    // (agents elsewhere must name one of them)
    let every = listen
        .strip_prefix("tcp/")
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok())
        .is_some_and(|a| a.ip().is_unspecified());
    let mut text = if every {
        String::new()
    } else {
        format!("CPSGD_JOIN={listen}\n")
    };
    if let Some(first) = agents.first() {
        text += &first.ca_line();
    }
    for (i, c) in agents.iter().enumerate() {
        text += &c.agent_lines(i);
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes the iceoryx2 config of the run's prefix where `iox2` finds it
/// when started in `out/iceoryx2`; returns that folder.
fn write_observer_config(out: &Path, prefix: &str) -> Result<std::path::PathBuf> {
    let dir = out.join(observer::OBSERVER_DIR);
    let file = dir.join(observer::OBSERVER_CONFIG);
    let text = observer::config_toml(prefix).map_err(|e| anyhow!("{e}"))?;
    std::fs::create_dir_all(file.parent().expect("a config file has a folder"))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    crate::output::write_atomic(&file, text.as_bytes())?;
    Ok(dir)
}

struct State<'a> {
    asm: Vec<Assembly<'a>>,
    decoder: Decoder,
    ready: usize,
    /// Per agent: its clock minus the orchestrator's, ns (0: the same).
    offsets: Vec<i64>,
    /// The measured clocks, for the summary.
    clocks: Vec<summary::AgentClock>,
    /// Per agent: it reported ready.
    is_ready: Vec<bool>,
    finished: Vec<bool>,
    started: Option<Instant>,
    /// The agents' and the orchestrator's CPU time over each experiment.
    cpu: cpu::Meter,
    /// Per agent: the error it stopped with (the first it sent).
    failed: Vec<Option<String>>,
    /// Per agent: the round and the agents it gave up waiting for.
    timeouts: Vec<Option<(u64, Vec<usize>)>>,
    error: Option<anyhow::Error>,
}

/// Applies one telemetry message; an error names the agent that sent it.
fn handle(st: &mut State<'_>, head: Head, payload: &[u8]) -> Result<()> {
    let agent = head.agent as usize;
    let e = head.experiment as usize;
    let event = st
        .decoder
        .decode(head, payload)
        .with_context(|| format!("agent {agent} sent bad telemetry"))?;
    let Some(event) = event else {
        return Ok(());
    };
    let bad = |m: anyhow::Error| m.context(format!("agent {agent} sent bad telemetry"));
    match event {
        Event::Ready(version) => {
            // a repeat would count one agent twice and start round 0 early
            anyhow::ensure!(
                !st.is_ready[agent],
                "agent {agent} sent bad telemetry: it reported ready twice"
            );
            node::version::check(format!("agent {agent}"), version)?;
            st.ready += 1;
            st.is_ready[agent] = true;
            st.started.get_or_insert_with(Instant::now);
            if st.ready == st.finished.len() {
                tracing::info!(agents = st.ready, "every agent is connected and ready");
            }
        }
        Event::Iterate { mut head, x } => {
            // onto the orchestrator's clock (an agent on another host)
            head.time_ns =
                shared::clock_offset::to_local(head.time_ns, st.offsets[agent]).unwrap_or(0);
            st.asm[e].iterate(agent, &head, x).map_err(bad)?
        }
        Event::Diverged(text) => {
            st.asm[e].divergence.get_or_insert(text);
        }
        Event::Done { status, stats } => {
            let a = &mut st.asm[e];
            anyhow::ensure!(
                a.done[agent].is_none(),
                "agent {agent} sent bad telemetry: experiment {e} ended twice"
            );
            a.done[agent] = Some((status, *stats));
            st.cpu.done(agent, e);
            if a.complete() {
                a.finish_trace()?;
            }
        }
        Event::Finished => st.finished[agent] = true,
        Event::Failed(text) => {
            st.failed[agent].get_or_insert(text);
        }
        Event::Timeout { round, missing } => {
            st.timeouts[agent].get_or_insert((round, missing));
        }
    }
    Ok(())
}

/// What supervising a run reads: the instance, where its files go, the
/// agent program, the run's prefix and how to start the agents.
struct Run<'a> {
    inst: &'a Instance,
    layout: &'a crate::output::Layout,
    node_bin: &'a Path,
    prefix: &'a str,
    opts: &'a spawn::Options,
}

impl Run<'_> {
    /// How long an agent has to start and connect.
    fn startup_limit(&self) -> Duration {
        Duration::from_millis(self.inst.plan.config.runtime.startup_timeout_ms)
    }
}

impl<'a> State<'a> {
    /// Nothing heard yet from the agents of `inst`; one assembly per
    /// experiment, its traces under `layout`.
    fn new(
        inst: &'a Instance,
        layout: &crate::output::Layout,
        bars: &crate::progress::Bars,
    ) -> Result<Self> {
        let plan = &inst.plan;
        let (n, experiments) = (plan.agents(), plan.experiments.len());
        Ok(Self {
            asm: (0..experiments)
                .map(|i| {
                    let dir = layout.experiment(&plan.experiments[i].name);
                    Assembly::new(inst, i, &dir, bars.clone())
                })
                .collect::<Result<_>>()?,
            decoder: Decoder::new(RunShape {
                dim: plan.problem.dim,
                experiments,
                neighbors: (0..n).map(|i| plan.graph.neighbors(i).to_vec()).collect(),
            }),
            ready: 0,
            offsets: vec![0; n],
            clocks: Vec::new(),
            is_ready: vec![false; n],
            finished: vec![false; n],
            started: None,
            cpu: cpu::Meter::new(n, experiments),
            failed: vec![None; n],
            timeouts: vec![None; n],
            error: None,
        })
    }
}

/// Starts (or admits) the agents, supervises them to the end of the run
/// and builds its outcome.
fn supervise(
    run: &Run<'_>,
    launches: &[spawn::AgentLaunch],
    hub: &mut Hub,
    bars: &crate::progress::Bars,
    credentials: &[Credentials],
) -> Result<Outcome> {
    let mut st = State::new(run.inst, run.layout, bars)?;
    let session = hub.session();
    let (mut agents, clocked) = start_agents(run, launches, session.as_ref(), credentials)?;
    let (partial, failure) = watch(
        run,
        hub,
        agents.as_mut(),
        &mut st,
        (session.as_ref(), &clocked),
    );
    agents.stop(Duration::from_secs(1));
    // what the agents sent before they stopped; bounded, so a stop ends
    // the run promptly even with a long queue
    let deadline = Instant::now() + Duration::from_millis(500);
    while Instant::now() < deadline && drain(hub, &mut st, DRAIN_SLICE) > 0 {}
    let failure = failure.or_else(|| st.error.take().map(|e| e.context("bad telemetry")));
    hub.stop_collecting();
    outcome(run, st, partial, failure)
}

/// Per agent: the host whose clock it reads, when that is not the
/// orchestrator's (measured at the start).
fn remote_hosts(launches: &[spawn::AgentLaunch], n: usize) -> Vec<Option<String>> {
    (0..n)
        .map(|i| {
            launches
                .get(i)
                .and_then(|l| l.remote.as_ref())
                .map(|r| r.host.clone())
        })
        .collect()
}

/// The control frames of agent `i` that the orchestrator starts: its
/// credentials first (the agent starts once its plan is in), then its
/// own data and plan. Agents that join had theirs from join.env.
fn started_frames(plan: &shared::config::Plan, credentials: &[Credentials], i: usize) -> Vec<u8> {
    let mut out = credentials
        .get(i)
        .map(frames::credentials)
        .unwrap_or_default();
    out.extend_from_slice(&agent_frames(plan, i));
    out
}

/// A run's agents, and per agent the host whose clock it reads when that
/// is not the orchestrator's.
type Started = (Box<dyn Fleet>, Vec<Option<String>>);

/// Starts the agents, or admits those that join; with them, per agent,
/// the host whose clock it reads when that is not the orchestrator's.
fn start_agents(
    run: &Run<'_>,
    launches: &[spawn::AgentLaunch],
    session: Option<&Session>,
    credentials: &[Credentials],
) -> Result<Started> {
    let plan = &run.inst.plan;
    // agents read their plan and their own data from stdin, not from
    // this folder or the data files: one on another host needs no copy of
    // them, and no agent parses another agent's data
    match (&run.opts.external, session) {
        // a build without zenoh has no session
        #[cfg(not(feature = "zenoh"))]
        (Some(_), Some(s)) => match *s {},
        #[cfg(feature = "zenoh")]
        (Some(listen), Some(s)) => {
            let how = external::Waiting {
                listen,
                prefix: run.prefix,
                limit: run.startup_limit(),
                logs: &run.layout.logs(),
                announce: run.opts.announce,
                stop: run.opts.stop,
            };
            let joined = external::Joined::admit(s, plan, &|i| agent_frames(plan, i), &how)?;
            let clocked = joined.hosts().into_iter().map(Some).collect();
            Ok((Box::new(joined), clocked))
        }
        _ => {
            let agents = Agents::spawn(
                run.node_bin,
                &|i| started_frames(plan, credentials, i),
                run.prefix,
                run.opts,
                launches,
                &run.layout.logs(),
                run.startup_limit(),
            )?;
            Ok((Box::new(agents), remote_hosts(launches, plan.agents())))
        }
    }
}

/// One pass of the supervision loop drains telemetry for at most this
/// long, so a stop request or an agent's exit is seen within it (plus one
/// message's work) however fast the agents publish.
const DRAIN_SLICE: Duration = Duration::from_millis(20);

/// Applies the telemetry queued in `hub` for at most `slice`; the first
/// bad message is kept in `st.error`. Returns how many were read.
fn drain(hub: &mut Hub, st: &mut State<'_>, slice: Duration) -> usize {
    let mut err = None;
    let r = hub.drain(Instant::now() + slice, &mut |h, p| {
        if err.is_none()
            && let Err(e) = handle(st, h, p)
        {
            err = Some(e);
        }
    });
    if let Some(e) = err {
        st.error.get_or_insert(e);
    }
    r.unwrap_or_else(|e| {
        st.error.get_or_insert(anyhow!("{e}"));
        0
    })
}

/// Drains telemetry and watches the agents until every one finished,
/// one failed, or a stop request came; returns why the run is partial
/// and its failure.
fn watch(
    run: &Run<'_>,
    hub: &mut Hub,
    agents: &mut dyn Fleet,
    st: &mut State<'_>,
    (session, clocked): (Option<&Session>, &[Option<String>]),
) -> (Option<String>, Option<anyhow::Error>) {
    let admitted = Instant::now();
    let mut started = false;
    loop {
        let got = drain(hub, st, DRAIN_SLICE);
        if !started && st.ready == st.finished.len() {
            start_rounds(run, agents, st, session, clocked);
            started = true;
        }
        if let Some(f) = failure_of(run, hub, agents, st, (started, admitted)) {
            return (None, Some(f));
        }
        if st.finished.iter().all(|&f| f) {
            return (None, release(agents));
        }
        if let Some(sig) = run.opts.stop.signal_name() {
            return (Some(format!("interrupted by {sig}")), None);
        }
        pace(got);
    }
}

/// Every agent is connected: the clocks of other hosts are measured,
/// then round 0 starts everywhere at once.
fn start_rounds(
    run: &Run<'_>,
    agents: &mut dyn Fleet,
    st: &mut State<'_>,
    session: Option<&Session>,
    clocked: &[Option<String>],
) {
    let plan = &run.inst.plan;
    let n = plan.agents();
    let deltas = match session {
        Some(s) => measure_clocks(s, run.prefix, plan, clocked, st, run.opts.stop),
        None => vec![Vec::new(); n],
    };
    let pids = (0..n)
        .map(|i| {
            agents
                .local_pid(i)
                .filter(|&p| cpu::runs_program(p, run.node_bin))
        })
        .collect();
    st.cpu.start(pids);
    agents.go(&|i| frames::go_payload(&deltas[i]));
}

/// What failed the run in this pass, if anything: agents that joined but
/// never reported ready, bad telemetry, an agent that ended before it
/// finished.
fn failure_of(
    run: &Run<'_>,
    hub: &mut Hub,
    agents: &mut dyn Fleet,
    st: &mut State<'_>,
    (started, admitted): (bool, Instant),
) -> Option<anyhow::Error> {
    // an agent the orchestrator started times out by itself or exits;
    // one that joined may die before it can be watched
    let limit = run.startup_limit();
    if !started
        && run.opts.external.is_some()
        && admitted.elapsed() > limit + Duration::from_secs(5)
    {
        let late: Vec<usize> = (0..st.is_ready.len())
            .filter(|&i| !st.is_ready[i])
            .collect();
        return Some(anyhow!(
            "agent(s) {late:?} joined but never reported ready within {limit:?}"
        ));
    }
    if let Some(e) = st.error.take() {
        return Some(e.context("bad telemetry"));
    }
    let (i, status) = agents
        .poll()
        .into_iter()
        .find(|&(i, status)| !(status.normal() && st.finished[i]))?;
    Some(diagnose(
        agents,
        i,
        status,
        &mut |st2: &mut State<'_>| drain(hub, st2, DRAIN_SLICE),
        st,
    ))
}

/// Every agent finished: ends the hold so they exit, and waits for them;
/// an error when some did not exit in time.
fn release(agents: &mut dyn Fleet) -> Option<anyhow::Error> {
    agents.release();
    let t = Instant::now();
    // a deadline, not an expectation: 64 agents leaving a loaded 2-core
    // machine can take seconds
    let exited = agents.wait_all(Duration::from_secs(60));
    tracing::info!(seconds = t.elapsed().as_secs_f64(), "the agents exited");
    (!exited).then(|| {
        anyhow!(
            "agent(s) {:?} did not exit within 60 s after finishing",
            agents.running()
        )
    })
}

/// Paces the supervision loop after a pass that read `got` messages.
fn pace(got: usize) {
    if got == 0 {
        std::thread::sleep(Duration::from_micros(500));
    } else if got < node::protocol::TELEMETRY_BUFFER {
        // Not behind: give the core to a runnable agent before polling
        // again. Polling straight on kept this process runnable for a
        // whole scheduler slice (about 0.25 ms) while an agent waited,
        // its neighbours stalled behind it: the default run's round-time
        // p99 was 4x higher (README, "Round-time tails"). A short sleep
        // instead cut less and cost throughput (each wake-up preempts an
        // agent).
        std::thread::yield_now();
    }
}

/// The run's outcome: every experiment's summary, and the CPU its rounds
/// cost.
fn outcome(
    run: &Run<'_>,
    mut st: State<'_>,
    mut partial: Option<String>,
    failure: Option<anyhow::Error>,
) -> Result<Outcome> {
    let experiments = st
        .asm
        .iter_mut()
        .enumerate()
        .map(|(i, a)| finalize(run.inst, i, a, run.layout))
        .collect::<Result<Vec<_>>>()?;
    if failure.is_some() && partial.is_none() {
        partial = Some("an agent failed".into());
    }
    let cpu = cpu_use(&run.inst.plan, &st);
    Ok(Outcome {
        experiments,
        partial,
        failure,
        leftovers: Vec::new(),
        clocks: st.clocks,
        cpu,
    })
}

/// Per experiment, the CPU its rounds cost (logged).
fn cpu_use(plan: &shared::config::Plan, st: &State<'_>) -> Vec<Option<cpu::CpuUse>> {
    let cpu: Vec<Option<cpu::CpuUse>> = (0..plan.experiments.len())
        .map(|e| st.cpu.usage(e))
        .collect();
    for (e, u) in cpu.iter().enumerate() {
        if let Some(u) = u {
            tracing::info!(
                experiment = %plan.experiments[e].name,
                seconds = u.window.as_secs_f64(),
                agents_cores_busy = ?u.agents_cores_busy,
                orchestrator_cores_busy = ?u.orchestrator_cores_busy,
                "CPU over the experiment's rounds"
            );
        }
    }
    cpu
}

/// Without zenoh no agent is on another host, and no session exists.
#[cfg(not(feature = "zenoh"))]
fn measure_clocks(
    session: &Session,
    _prefix: &str,
    _plan: &shared::config::Plan,
    _clocked: &[Option<String>],
    _st: &mut State<'_>,
    _stop: crate::stop::StopToken,
) -> Vec<Vec<(usize, i64)>> {
    match *session {}
}

/// Request/response exchanges per agent whose clock is measured.
#[cfg(feature = "zenoh")]
const CLOCK_EXCHANGES: usize = 16;

/// How long measuring every agent's clock may take, in all.
#[cfg(feature = "zenoh")]
const CLOCK_DEADLINE: Duration = Duration::from_secs(10);

/// Measures the clock of every agent on another host (`clocked[i]` names
/// its host) against the orchestrator's; records the offsets in `st`.
/// Returns, per agent, its neighbours on other hosts with their clock
/// minus the agent's (neighbours on its own host share its clock: 0, not
/// sent, so latencies within a host stay exact).
#[cfg(feature = "zenoh")]
fn measure_clocks(
    session: &Session,
    prefix: &str,
    plan: &shared::config::Plan,
    clocked: &[Option<String>],
    st: &mut State<'_>,
    stop: crate::stop::StopToken,
) -> Vec<Vec<(usize, i64)>> {
    use node::protocol::clock::exchanges;
    let n = plan.agents();
    // every agent at once, under one deadline (a silent agent costs it
    // once, not once per agent); a stop request ends them all
    let deadline = Instant::now() + CLOCK_DEADLINE;
    let measured: Vec<(usize, _)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..n)
            .filter(|&i| clocked[i].is_some())
            .map(|i| {
                s.spawn(move || {
                    let stopped = || stop.requested();
                    let x = exchanges(session, prefix, i, CLOCK_EXCHANGES, deadline, &stopped);
                    (i, x.map(|x| shared::clock_offset::estimate(&x)))
                })
            })
            .collect();
        handles.into_iter().filter_map(|h| h.join().ok()).collect()
    });
    for (i, got) in measured {
        match got {
            Ok(Some(c)) => {
                st.offsets[i] = c.offset_ns;
                st.clocks.push(summary::AgentClock {
                    agent: i,
                    offset_ns: c.offset_ns,
                    uncertainty_ns: c.uncertainty_ns,
                });
            }
            Ok(None) => tracing::warn!(agent = i, "no answer to clock queries"),
            Err(e) => tracing::warn!(agent = i, "cannot measure the clock: {e}"),
        }
    }
    (0..n)
        .map(|i| {
            plan.graph
                .neighbors(i)
                .iter()
                .filter(|&&j| clocked[i] != clocked[j])
                .map(|&j| (j, st.offsets[j].saturating_sub(st.offsets[i])))
                .collect()
        })
        .collect()
}

/// The control frames of agent `i`: its own data and initial point (when
/// the config reads files), then the config it runs.
fn agent_frames(plan: &shared::config::Plan, i: usize) -> Vec<u8> {
    use frames::{DATA, PLAN, X0, frame};
    let share = plan.agent_share(i);
    let mut out = Vec::new();
    if let Some(d) = &share.data {
        out.extend_from_slice(&frame(DATA, d.as_bytes()));
    }
    if let Some(x) = &share.x0 {
        out.extend_from_slice(&frame(X0, x.as_bytes()));
    }
    out.extend_from_slice(&frame(PLAN, share.config.to_toml().as_bytes()));
    out
}

/// Explains the first agent failure. When agents time out waiting, the
/// one they wait for is the culprit (stopped, hung or overloaded), not the
/// first waiter to give up: failures are collected for a moment so the
/// waits-for picture is complete.
fn diagnose(
    agents: &mut dyn Fleet,
    first: usize,
    status: Exit,
    drain: &mut dyn FnMut(&mut State<'_>) -> usize,
    st: &mut State<'_>,
) -> anyhow::Error {
    let mut exits = vec![(first, status)];
    let start = Instant::now();
    let tail = |agents: &dyn Fleet, i: usize| {
        let t = agents.stderr_tail(i, 12);
        if t.is_empty() {
            String::new()
        } else {
            format!("\n--- last lines of agent {i}'s stderr ---\n{t}")
        }
    };
    drain(st);
    let left = matches!(status, Exit::Left);
    if left || st.timeouts.iter().any(Option::is_some) || st.failed[first].is_some() {
        // others are likely about to time out too, or the first to fail
        // only reported a neighbour that died (across hosts, a peer's
        // death can be noticed before its own exit is, and an agent that
        // left says why on another path than its departure)
        while start.elapsed() < Duration::from_millis(600) {
            drain(st);
            exits.extend(agents.poll());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // an agent that died without a word is the cause, not those that
    // reported losing it
    let no_timeouts = st.timeouts.iter().all(Option::is_none);
    if let Some(&(silent, status)) = exits
        .iter()
        .find(|(i, s)| !s.success() && st.failed[*i].is_none() && no_timeouts)
        && silent != first
    {
        return anyhow!(
            "agent {silent} ({}) {} before finishing{}",
            agents.who(silent),
            status.describe(),
            tail(agents, silent)
        );
    }
    let (suspects, waiters, round) = culprits(&st.timeouts);
    let reason = |i: usize| {
        st.failed[i]
            .as_ref()
            .map(|m| format!(": {m}"))
            .unwrap_or_default()
    };
    if !suspects.is_empty() {
        let names: Vec<String> = suspects.iter().map(|a| a.to_string()).collect();
        return anyhow!(
            "agent {} stopped responding (stopped, hung or overloaded): agent(s) {:?} timed out waiting for its round-{round} message{}",
            names.join(", "),
            waiters,
            tail(agents, suspects[0])
        );
    }
    anyhow!(
        "agent {first} ({}) {} before finishing{}{}",
        agents.who(first),
        status.describe(),
        reason(first),
        tail(agents, first)
    )
}

/// From every agent's structured timeout (the round and the agents it
/// waited for): the agents waited for that did not time out themselves
/// (the culprits), the agents that timed out, and the round waited for.
fn culprits(timeouts: &[Option<(u64, Vec<usize>)>]) -> (Vec<usize>, Vec<usize>, u64) {
    let waiters: Vec<usize> = (0..timeouts.len())
        .filter(|&a| timeouts[a].is_some())
        .collect();
    let mut suspects: Vec<usize> = timeouts
        .iter()
        .flatten()
        .flat_map(|(_, missing)| missing.iter().copied())
        .filter(|a| !waiters.contains(a))
        .collect();
    suspects.sort_unstable();
    suspects.dedup();
    let round = timeouts
        .iter()
        .flatten()
        .find(|(_, missing)| missing.iter().any(|m| suspects.contains(m)))
        .map_or(0, |(r, _)| *r);
    (suspects, waiters, round)
}

fn finalize(
    inst: &Instance,
    index: usize,
    a: &mut Assembly<'_>,
    layout: &crate::output::Layout,
) -> Result<ExperimentSummary> {
    a.finish_trace()?;
    let complete = a.complete();
    let statuses: Vec<Status> = a.done.iter().flatten().map(|(s, _)| *s).collect();
    let (status, error) = if !complete {
        (
            summary::Status::Stopped,
            Some("the run ended before this experiment finished".to_string()),
        )
    } else if statuses.contains(&Status::Diverged) || a.divergence.is_some() {
        (
            summary::Status::Diverged,
            a.divergence.clone().or(Some("an agent diverged".into())),
        )
    } else if statuses.contains(&Status::Aborted) {
        (
            summary::Status::Failed,
            Some("aborted without a divergence report".into()),
        )
    } else {
        (summary::Status::Ok, None)
    };
    let wall = a
        .done
        .iter()
        .flatten()
        .map(|(_, s)| s.wall_ns)
        .max()
        .unwrap_or(0) as f64
        / 1e9;
    tracing::info!(
        experiment = %inst.plan.experiments[index].name,
        status = status.name(),
        rounds = a.progress.last.map_or(0, |r| r.round),
        seconds = wall,
        "experiment ended"
    );
    let mut summary = experiment_summary(inst, index, &a.progress, status, error, wall);
    let stats: Vec<(usize, &AgentStats)> = a
        .done
        .iter()
        .enumerate()
        .filter_map(|(i, d)| d.as_ref().map(|(_, s)| (i, s)))
        .collect();
    if !stats.is_empty() {
        let dir = layout.experiment(&inst.plan.experiments[index].name);
        summary.latency = Some(write_latency(&dir, &stats)?);
        let rounds = stats.iter().map(|(_, s)| s.rounds).min().unwrap_or(0);
        summary.rounds_per_second = (wall > 0.0).then(|| rounds as f64 / wall);
        a.bars.finish(index, status.name(), rounds, wall);
        summary.bytes_published = Some(stats.iter().map(|(_, s)| s.bytes_published).sum());
        summary.agent_peak_rss_kib = stats.iter().map(|(_, s)| s.peak_rss_kib).max();
        summary.clock_anomalies = Some(stats.iter().map(|(_, s)| s.clock_anomalies).sum());
        summary.bytes_delivered = Some(
            stats
                .iter()
                .map(|(_, s)| s.bytes_received.iter().sum::<u64>())
                .sum(),
        );
    } else {
        a.bars.finish(index, status.name(), 0, 0.0);
    }
    Ok(summary)
}

fn write_latency(dir: &Path, stats: &[(usize, &AgentStats)]) -> Result<Latency> {
    // the decoder only accepts histograms of the standard bounds, so a
    // merge cannot fail; if it ever did, the run fails naming the agent
    let merge = |pick: &dyn Fn(&AgentStats) -> Vec<&Histogram<u64>>| -> Result<Histogram<u64>> {
        let mut m = histogram();
        for (i, s) in stats {
            for h in pick(s) {
                m.add(h).map_err(|e| {
                    anyhow!("agent {i} sent a histogram that does not merge: {e:?}")
                })?;
            }
        }
        Ok(m)
    };
    let dur = |s: &AgentStats| Duration::from_nanos(s.wall_ns);
    let per_agent = |pick: &dyn Fn(&AgentStats) -> &Histogram<u64>| -> Vec<(String, &Histogram<u64>, Duration)> {
        stats.iter().map(|(i, s)| (format!("agent{i}"), pick(s), dur(s))).collect()
    };
    write_hlog(
        &dir.join("round_time.hlog"),
        "round time per agent",
        &per_agent(&|s| &s.round_time),
    )?;
    write_hlog(
        &dir.join("exchange.hlog"),
        "exchange latency per agent",
        &per_agent(&|s| &s.exchange),
    )?;
    let mut edges = Vec::new();
    for (i, s) in stats {
        for (slot, &j) in s.neighbors.iter().enumerate() {
            edges.push((format!("{j}-to-{i}"), &s.message[slot], dur(s)));
        }
    }
    write_hlog(
        &dir.join("message.hlog"),
        "message latency per directed edge",
        &edges,
    )?;
    let mut phases = Vec::new();
    for (i, s) in stats {
        for (p, name) in PHASES.iter().enumerate() {
            phases.push((format!("agent{i}-{name}"), &s.phases[p], dur(s)));
        }
    }
    write_hlog(&dir.join("phases.hlog"), "phase times per agent", &phases)?;
    let phase = |p: usize| merge(&|s| vec![&s.phases[p]]).map(|h| Percentiles::of(&h));
    Ok(Latency {
        round_time: Percentiles::of(&merge(&|s| vec![&s.round_time])?),
        exchange: Percentiles::of(&merge(&|s| vec![&s.exchange])?),
        message: Percentiles::of(&merge(&|s| s.message.iter().collect())?),
        gradient: phase(0)?,
        encode: phase(1)?,
        wait: phase(2)?,
        decode: phase(3)?,
        step: phase(4)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_culprit_is_named_from_structured_timeouts() {
        // agent 3 hung: its neighbours 2 and 4 time out waiting for it;
        // agent 1 times out waiting for agent 2, which itself timed out
        let mut t: Vec<Option<(u64, Vec<usize>)>> = vec![None; 6];
        t[2] = Some((30, vec![3]));
        t[4] = Some((30, vec![3, 5]));
        t[1] = Some((31, vec![2]));
        let (suspects, waiters, round) = culprits(&t);
        assert_eq!(suspects, [3, 5]);
        assert_eq!(waiters, [1, 2, 4]);
        assert_eq!(round, 30);
        // no timeouts: no culprit
        assert_eq!(culprits(&[None, None]).0, Vec::<usize>::new());
    }
}
