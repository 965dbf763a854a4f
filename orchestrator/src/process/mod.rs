//! The process engine: one `cpsgd-node` per agent over iceoryx2, supervised
//! by the orchestrator, which rebuilds the traces from telemetry and writes
//! the latency histograms.

mod assemble;
pub mod latency;
pub mod layout;
pub mod spawn;

use crate::command::run::experiment_summary;
use crate::summary::{ExperimentSummary, Latency};
use anyhow::{Context as _, Result, anyhow};
use assemble::Assembly;
use hdrhistogram::Histogram;
use latency::{Percentiles, write_hlog};
use node::stats::{AgentStats, PHASES, histogram};
use node::telemetry::{Collector, Collectors, Head, Status, kind};
use node::transport::cleanup;
use node::transport::iox;
use node::transport::names;
use node::transport::telemetry_iox::IoxCollector;
use node::transport::telemetry_zenoh::ZenohCollector;
use node::transport::zenoh_session;
use shared::engine::Instance;
use spawn::{Agents, describe};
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
}

/// Runs every experiment of `inst` on agent processes.
pub fn run(
    inst: &Instance,
    out: &Path,
    node_bin: &Path,
    opts: &spawn::Options,
    bars: &crate::progress::Bars,
) -> Result<Outcome> {
    let prefix = names::new_prefix(std::process::id());
    let n = inst.plan.agents();
    let cfg = iox::config(&prefix).map_err(|e| anyhow!("{e}"))?;
    let watch = write_observer_config(out, &prefix)?;
    if opts.announce && std::io::stderr().is_terminal() {
        eprintln!(
            "watch it with iceoryx2's tools: cd {} && iox2 service list",
            watch.display()
        );
    }
    let plane = layout::Plane::from_name(&opts.transport)
        .with_context(|| format!("unknown transport {:?}", opts.transport))?;
    let lay = layout::layout(&inst.plan.graph, plane, opts.hosts.as_ref())?;
    if let Some(h) = &opts.hosts {
        let limit = Duration::from_millis(inst.plan.config.runtime.startup_timeout_ms);
        layout::probe(h, node_bin, limit)?;
    }
    let result = {
        let ionode = iox::node(&cfg, "orchestrator").map_err(|e| anyhow!("{e}"))?;
        cleanup::restrict_permissions(&prefix);
        let mut collectors = Collectors(vec![Box::new(
            IoxCollector::create(&ionode, n).map_err(|e| anyhow!("{e}"))?,
        )]);
        // agents on other hosts send their telemetry over zenoh
        let session = match &lay.orchestrator {
            Some(endpoint) => {
                let s = zenoh_session::open(std::slice::from_ref(endpoint), &[])
                    .map_err(|e| anyhow!("{e}"))?;
                collectors.0.push(Box::new(
                    ZenohCollector::create(&s, &prefix).map_err(|e| anyhow!("{e}"))?,
                ));
                Some(s)
            }
            None => None,
        };
        let r = supervise(
            inst,
            out,
            node_bin,
            &prefix,
            opts,
            &lay.launches,
            collectors,
            bars,
        );
        if let Some(s) = session {
            zenoh_session::close(s);
        }
        r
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

/// Writes the iceoryx2 config of the run's prefix where `iox2` finds it
/// when started in `out/iceoryx2`; returns that folder.
fn write_observer_config(out: &Path, prefix: &str) -> Result<std::path::PathBuf> {
    let dir = out.join(names::OBSERVER_DIR);
    let file = dir.join(names::OBSERVER_CONFIG);
    let text = iox::config_toml(prefix).map_err(|e| anyhow!("{e}"))?;
    std::fs::create_dir_all(file.parent().expect("a config file has a folder"))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    crate::output::write_atomic(&file, text.as_bytes())?;
    Ok(dir)
}

struct State<'a> {
    asm: Vec<Assembly<'a>>,
    ready: usize,
    finished: Vec<bool>,
    started: Option<Instant>,
    failed: Vec<(usize, String)>,
    error: Option<anyhow::Error>,
    parts: Vec<Vec<u8>>,
}

fn handle(st: &mut State<'_>, head: Head, payload: &[u8]) -> Result<()> {
    let agent = head.agent as usize;
    let e = head.experiment as usize;
    match head.kind {
        kind::READY => {
            st.ready += 1;
            st.started.get_or_insert_with(Instant::now);
            if st.ready == st.finished.len() {
                tracing::info!(agents = st.ready, "every agent is connected and ready");
            }
        }
        kind::ITERATE => {
            let a = st
                .asm
                .get_mut(e)
                .with_context(|| format!("telemetry for unknown experiment {e}"))?;
            a.iterate(agent, head.round, head.bits, head.wire_bytes, payload)?;
        }
        kind::DIVERGED => {
            let a = st
                .asm
                .get_mut(e)
                .with_context(|| format!("telemetry for unknown experiment {e}"))?;
            a.divergence
                .get_or_insert_with(|| String::from_utf8_lossy(payload).into_owned());
        }
        kind::STATS_PART => {
            let buf = st
                .parts
                .get_mut(agent)
                .with_context(|| format!("unknown agent {agent}"))?;
            anyhow::ensure!(
                head.round as usize == buf.len() && head.bits <= 1 << 30,
                "agent {agent}: statistics part at offset {} after {} bytes",
                head.round,
                buf.len()
            );
            buf.extend_from_slice(payload);
        }
        kind::DONE => {
            let a = st
                .asm
                .get_mut(e)
                .with_context(|| format!("telemetry for unknown experiment {e}"))?;
            let status = Status::from_u32(head.status)
                .with_context(|| format!("bad status {}", head.status))?;
            let record = std::mem::take(
                st.parts
                    .get_mut(agent)
                    .with_context(|| format!("unknown agent {agent}"))?,
            );
            let stats = AgentStats::decode(&record).map_err(|m| anyhow!("agent {agent}: {m}"))?;
            *a.done
                .get_mut(agent)
                .with_context(|| format!("unknown agent {agent}"))? = Some((status, stats));
            if a.complete() {
                a.finish_trace()?;
            }
        }
        kind::FINISHED => {
            if let Some(f) = st.finished.get_mut(agent) {
                *f = true;
            }
        }
        kind::FAILED => st
            .failed
            .push((agent, String::from_utf8_lossy(payload).into_owned())),
        k => anyhow::bail!("telemetry of unknown kind {k} from agent {agent}"),
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn supervise(
    inst: &Instance,
    out: &Path,
    node_bin: &Path,
    prefix: &str,
    opts: &spawn::Options,
    launches: &[spawn::AgentLaunch],
    mut collector: Collectors,
    bars: &crate::progress::Bars,
) -> Result<Outcome> {
    let n = inst.plan.agents();
    let mut st = State {
        asm: (0..inst.plan.experiments.len())
            .map(|i| Assembly::new(inst, i, out, bars.clone()))
            .collect::<Result<_>>()?,
        ready: 0,
        finished: vec![false; n],
        started: None,
        failed: Vec::new(),
        error: None,
        parts: vec![Vec::new(); n],
    };
    // agents read their plan from stdin, not from this folder: one on
    // another host needs no copy of it
    let plan = inst.plan.config.to_toml().into_bytes();
    let mut agents = Agents::spawn(node_bin, &plan, prefix, opts, launches, &out.join("logs"))?;
    let mut partial = None;
    let mut failure: Option<anyhow::Error> = None;
    // one pass of the supervision loop drains telemetry for at most this
    // long, so a stop request or an agent's exit is seen within it (plus
    // one message's work) however fast the agents publish
    const DRAIN_SLICE: Duration = Duration::from_millis(20);
    let drain = |collector: &mut Collectors, st: &mut State<'_>, slice: Duration| -> usize {
        let mut err = None;
        let r = collector.drain(Instant::now() + slice, &mut |h, p| {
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
    };
    let mut started = false;
    loop {
        let got = drain(&mut collector, &mut st, DRAIN_SLICE);
        if !started && st.ready == n {
            // every agent is connected: round 0 starts everywhere at once
            agents.go();
            started = true;
        }
        if let Some(e) = st.error.take() {
            failure = Some(e.context("bad telemetry"));
            break;
        }
        for (i, status) in agents.poll() {
            if !(status.success() && st.finished[i]) {
                failure = Some(diagnose(
                    &mut agents,
                    i,
                    status,
                    &mut |st2: &mut State<'_>| drain(&mut collector, st2, DRAIN_SLICE),
                    &mut st,
                ));
                break;
            }
        }
        if failure.is_some() {
            break;
        }
        if st.finished.iter().all(|&f| f) {
            agents.release();
            let t = Instant::now();
            // a deadline, not an expectation: 64 agents leaving a loaded
            // 2-core machine can take seconds
            let exited = agents.wait_all(Duration::from_secs(60));
            tracing::info!(seconds = t.elapsed().as_secs_f64(), "the agents exited");
            if !exited {
                failure = Some(anyhow!(
                    "agent(s) {:?} did not exit within 60 s after finishing",
                    agents.running()
                ));
            }
            break;
        }
        if let Some(sig) = node::signals::signal().filter(|_| node::signals::requested()) {
            partial = Some(format!(
                "interrupted by {}",
                if sig == libc::SIGINT {
                    "SIGINT"
                } else {
                    "SIGTERM"
                }
            ));
            break;
        }
        if got == 0 {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    agents.stop(Duration::from_secs(1));
    // what the agents sent before they stopped; bounded, so a stop ends
    // the run promptly even with a long queue
    let deadline = Instant::now() + Duration::from_millis(500);
    while Instant::now() < deadline && drain(&mut collector, &mut st, DRAIN_SLICE) > 0 {}
    if failure.is_none()
        && let Some(e) = st.error.take()
    {
        failure = Some(e.context("bad telemetry"));
    }
    drop(collector);
    let experiments = st
        .asm
        .iter_mut()
        .enumerate()
        .map(|(i, a)| finalize(inst, i, a, out))
        .collect::<Result<Vec<_>>>()?;
    if failure.is_some() && partial.is_none() {
        partial = Some("an agent failed".into());
    }
    Ok(Outcome {
        experiments,
        partial,
        failure,
        leftovers: Vec::new(),
    })
}

/// Explains the first agent failure. When agents time out waiting, the
/// one they wait for is the culprit (stopped, hung or overloaded), not the
/// first waiter to give up: failures are collected for a moment so the
/// waits-for picture is complete.
fn diagnose(
    agents: &mut Agents,
    first: usize,
    status: std::process::ExitStatus,
    drain: &mut dyn FnMut(&mut State<'_>) -> usize,
    st: &mut State<'_>,
) -> anyhow::Error {
    let mut exits = vec![(first, status)];
    let tail = |agents: &Agents, i: usize| {
        let t = agents.stderr_tail(i, 12);
        if t.is_empty() {
            String::new()
        } else {
            format!("\n--- last lines of agent {i}'s stderr ---\n{t}")
        }
    };
    let start = Instant::now();
    let timeouts_of = |st: &State<'_>| {
        st.failed
            .iter()
            .filter_map(|(a, m)| node::runtime::parse_timeout(m).map(|w| (*a, w)))
            .collect::<Vec<_>>()
    };
    drain(st);
    let reported = |st: &State<'_>, i: usize| st.failed.iter().any(|(a, _)| *a == i);
    if !timeouts_of(st).is_empty() || reported(st, first) {
        // others are likely about to time out too, or the first to fail
        // only reported a neighbour that died (across hosts, a peer's
        // death can be noticed before its own exit is)
        while start.elapsed() < Duration::from_millis(600) {
            drain(st);
            exits.extend(agents.poll());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // an agent that died without a word is the cause, not those that
    // reported losing it
    if let Some(&(silent, status)) = exits
        .iter()
        .find(|(i, s)| !s.success() && !reported(st, *i) && timeouts_of(st).is_empty())
        && silent != first
    {
        return anyhow!(
            "agent {silent} (pid {}) {} before finishing{}",
            agents.pid(silent),
            describe(status),
            tail(agents, silent)
        );
    }
    let timeouts = timeouts_of(st);
    let waiters: Vec<usize> = timeouts.iter().map(|(a, _)| *a).collect();
    let mut suspects: Vec<usize> = timeouts
        .iter()
        .flat_map(|(_, w)| w.missing.iter().copied())
        .filter(|a| !waiters.contains(a))
        .collect();
    suspects.sort_unstable();
    suspects.dedup();
    let reason = |i: usize| {
        st.failed
            .iter()
            .find(|(a, _)| *a == i)
            .map(|(_, m)| format!(": {m}"))
            .unwrap_or_default()
    };
    if !suspects.is_empty() {
        let names: Vec<String> = suspects.iter().map(|a| a.to_string()).collect();
        let mut w = waiters.clone();
        w.sort_unstable();
        let round = timeouts
            .iter()
            .find(|(_, t)| t.missing.iter().any(|m| suspects.contains(m)))
            .map_or(0, |(_, t)| t.round);
        return anyhow!(
            "agent {} stopped responding (stopped, hung or overloaded): agent(s) {:?} timed out waiting for its round-{round} message{}",
            names.join(", "),
            w,
            tail(agents, suspects[0])
        );
    }
    anyhow!(
        "agent {first} (pid {}) {} before finishing{}{}",
        agents.pid(first),
        describe(status),
        reason(first),
        tail(agents, first)
    )
}

fn finalize(
    inst: &Instance,
    index: usize,
    a: &mut Assembly<'_>,
    out: &Path,
) -> Result<ExperimentSummary> {
    a.finish_trace()?;
    let complete = a.complete();
    let statuses: Vec<Status> = a.done.iter().flatten().map(|(s, _)| *s).collect();
    let (status, error) = if !complete {
        (
            "stopped",
            Some("the run ended before this experiment finished".to_string()),
        )
    } else if statuses.contains(&Status::Diverged) || a.divergence.is_some() {
        (
            "diverged",
            a.divergence.clone().or(Some("an agent diverged".into())),
        )
    } else if statuses.contains(&Status::Aborted) {
        ("failed", Some("aborted without a divergence report".into()))
    } else {
        ("ok", None)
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
        status,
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
        let dir = out.join(&inst.plan.experiments[index].name);
        summary.latency = Some(write_latency(&dir, &stats)?);
        let rounds = stats.iter().map(|(_, s)| s.rounds).min().unwrap_or(0);
        summary.rounds_per_second = (wall > 0.0).then(|| rounds as f64 / wall);
        a.bars.finish(index, status, rounds, wall);
        summary.bytes_published = Some(stats.iter().map(|(_, s)| s.bytes_published).sum());
        summary.agent_peak_rss_kib = stats.iter().map(|(_, s)| s.peak_rss_kib).max();
        summary.bytes_delivered = Some(
            stats
                .iter()
                .map(|(_, s)| s.bytes_received.iter().sum::<u64>())
                .sum(),
        );
    } else {
        a.bars.finish(index, status, 0, 0.0);
    }
    Ok(summary)
}

fn write_latency(dir: &Path, stats: &[(usize, &AgentStats)]) -> Result<Latency> {
    let merge = |pick: &dyn Fn(&AgentStats) -> Vec<&Histogram<u64>>| {
        let mut m = histogram();
        for (_, s) in stats {
            for h in pick(s) {
                m.add(h).expect("same bounds");
            }
        }
        m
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
    let phase = |p: usize| Percentiles::of(&merge(&|s| vec![&s.phases[p]]));
    Ok(Latency {
        round_time: Percentiles::of(&merge(&|s| vec![&s.round_time])),
        exchange: Percentiles::of(&merge(&|s| vec![&s.exchange])),
        message: Percentiles::of(&merge(&|s| s.message.iter().collect())),
        gradient: phase(0),
        encode: phase(1),
        wait: phase(2),
        decode: phase(3),
        step: phase(4),
    })
}
