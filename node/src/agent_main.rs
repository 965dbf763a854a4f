//! The `cpsgd-node` program: one agent of a cpsgd run, started by the
//! orchestrator. Both the `cpsgd-node` binary and `cpsgd` itself (run under
//! the name `cpsgd-node`) enter through [`main`].
//!
//! Exit codes: 0 every experiment ran (divergence of an experiment is
//! reported through telemetry, not as a failure of the process); 1 the
//! agent failed (protocol error, timeout, transport, stop request); 2 bad
//! arguments or config.

use crate::fault::{Fault, Faulty};
use crate::runtime::{self, NodeError};
use crate::signals;
use crate::telemetry::{Head, TelemetrySink, kind};
use crate::transport::iox::{self, IoxPorts, WaitStrategy};
use crate::transport::telemetry_iox::IoxTelemetry;
use crate::transport::uds::UdsTransport;
use crate::transport::{Transport, TransportKind};
use clap::Parser;
use shared::config::{Config, Plan, WaitKind};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// One agent of a cpsgd run (started by `cpsgd run`).
#[derive(Debug, Parser)]
#[command(name = "cpsgd-node", version)]
struct Args {
    /// The resolved config of the run.
    #[arg(long)]
    config: PathBuf,
    /// This agent's index.
    #[arg(long)]
    agent: usize,
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    prefix: String,
    /// How messages travel between agents (telemetry always uses iceoryx2).
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    transport: TransportKind,
    /// Benchmark mode: exchange messages of this many payload bytes, with
    /// no gradient and no codec, instead of running the experiments.
    #[arg(long)]
    bench_payload: Option<usize>,
    /// Run this seed instead of the config's (one of a run's several seeds).
    #[arg(long)]
    seed: Option<u64>,
}

/// Runs one agent; the process's exit code.
pub fn main() -> ExitCode {
    let args = Args::parse();
    signals::install();
    crate::control::watch_stdin();
    let id = args.agent;
    let plan = match std::fs::read_to_string(&args.config)
        .map_err(|e| format!("cannot read {}: {e}", args.config.display()))
        .and_then(|t| Config::parse(&t).map_err(|e| e.to_string()))
        .and_then(|mut c| {
            if let Some(s) = args.seed {
                c.seed = s;
            }
            Plan::resolve(c).map_err(|e| e.to_string())
        }) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("agent {id}: bad config: {e}");
            return ExitCode::from(2);
        }
    };
    if id >= plan.agents() {
        eprintln!("agent {id}: the graph has only {} agents", plan.agents());
        return ExitCode::from(2);
    }
    match run(&plan, id, &args.prefix, args.transport, args.bench_payload) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {id}: error: {e}");
            ExitCode::from(1)
        }
    }
}

/// After the last experiment an agent stays, its ports open, until the
/// orchestrator releases it, so neighbours can still read its last messages.
fn wait_for_release() {
    let start = Instant::now();
    while !crate::control::closed() && start.elapsed() < Duration::from_secs(600) {
        if signals::signal().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Runs the agent over `transport`, with an injected fault if asked, and
/// stays until released.
fn drive<T: Transport>(
    plan: &Plan,
    id: usize,
    bench: Option<usize>,
    fault: Option<Fault>,
    transport: &mut T,
    telemetry: &mut IoxTelemetry,
) -> Result<(), NodeError> {
    let r = match (fault, bench) {
        (Some(f), _) => {
            let mut faulty = Faulty::new(transport, f);
            runtime::run(plan, id, &mut faulty, telemetry)
        }
        (None, Some(n)) => crate::exchange::run(plan, id, n, transport, telemetry),
        (None, None) => runtime::run(plan, id, transport, telemetry),
    };
    if r.is_ok() {
        wait_for_release();
    }
    r
}

fn run(
    plan: &Plan,
    id: usize,
    prefix: &str,
    kind: TransportKind,
    bench: Option<usize>,
) -> Result<(), NodeError> {
    let cfg = iox::config(prefix)?;
    let node = iox::node(&cfg, &format!("agent{id}"))?;
    let d = plan.problem.dim;
    let max_payload = plan
        .experiments
        .iter()
        .map(|e| {
            e.compressor
                .build(d, plan.config.wire_float)
                .map(|c| c.payload_len())
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(NodeError::Setup)?
        .into_iter()
        .max()
        .unwrap_or(1)
        .max(bench.unwrap_or(0));
    let wait = match plan.config.runtime.wait {
        WaitKind::Block => WaitStrategy::Block,
        WaitKind::Spin => WaitStrategy::Spin,
        WaitKind::SpinThenBlock => {
            WaitStrategy::SpinThenBlock(Duration::from_micros(plan.config.runtime.spin_us))
        }
    };
    let fault = Fault::from_env(id).map_err(NodeError::Setup)?;
    let mut telemetry =
        IoxTelemetry::open(&node, plan.agents(), crate::telemetry::max_sample_len(d))?;
    let result = match kind {
        TransportKind::Iceoryx2 => {
            let buffer = crate::transport::names::outbox_buffer(plan);
            let ports = IoxPorts::open(&node, &plan.graph, id, max_payload, buffer)?;
            let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
            let mut transport = ports.transport(wait, plan.agents() > cores)?;
            drive(plan, id, bench, fault, &mut transport, &mut telemetry)
        }
        TransportKind::Uds => {
            let mut transport = UdsTransport::open(prefix, &plan.graph, id, max_payload)?;
            drive(plan, id, bench, fault, &mut transport, &mut telemetry)
        }
    };
    if let Err(e) = &result {
        // best effort: the orchestrator also reads our stderr. A timeout
        // goes as data too, so the orchestrator can tell whom every agent
        // waited for without reading text.
        if let NodeError::Timeout {
            missing,
            experiment,
            round,
            ..
        } = e
        {
            let head = Head {
                kind: kind::TIMEOUT,
                agent: id as u32,
                experiment: *experiment as u32,
                round: *round,
                ..Head::default()
            };
            let _ = telemetry.send(head, missing.len() * 4, &mut |out| {
                crate::telemetry::write_missing(missing, out)
            });
        }
        let text = e.to_string();
        let head = Head {
            kind: kind::FAILED,
            agent: id as u32,
            ..Head::default()
        };
        let _ = telemetry.send(head, text.len(), &mut |out| {
            out.copy_from_slice(text.as_bytes())
        });
    }
    result
}
