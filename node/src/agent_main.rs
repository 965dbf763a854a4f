//! The `cpsgd-node` program: one agent of a cpsgd run, started by the
//! orchestrator. Both the `cpsgd-node` binary and `cpsgd` itself (run under
//! the name `cpsgd-node`) enter through [`main`].
//!
//! Exit codes: 0 every experiment ran (divergence of an experiment is
//! reported through telemetry, not as a failure of the process); 1 the
//! agent failed (protocol error, timeout, transport, stop request); 2 bad
//! arguments or config.

use crate::control::Control;
use crate::error::NodeError;
use crate::fault::{Fault, Faulty, FaultySink};
use crate::runtime;
use crate::signals;
use crate::telemetry::{Head, TelemetrySink, kind};
#[cfg(feature = "zenoh")]
use crate::transport::credentials::Credentials;
use crate::transport::iox::{self, IoxPorts, WaitStrategy};
#[cfg(feature = "zenoh")]
use crate::transport::mixed::MixedTransport;
use crate::transport::telemetry_iox::IoxTelemetry;
#[cfg(feature = "zenoh")]
use crate::transport::telemetry_zenoh::ZenohTelemetry;
use crate::transport::uds::UdsTransport;
#[cfg(feature = "zenoh")]
use crate::transport::zenoh_peer::ZenohTransport;
use crate::transport::zenoh_session;
use crate::transport::{Transport, TransportKind};
use clap::Parser;
use shared::config::{AgentInputs, Config, Plan, WaitKind};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// One agent of a cpsgd run (started by `cpsgd run`).
#[derive(Debug, Parser)]
#[command(name = "cpsgd-node", version = crate::version::VERSION)]
struct Args {
    /// The resolved config of the run (default: the plan the orchestrator
    /// sends on stdin).
    #[arg(long)]
    config: Option<PathBuf>,
    /// This agent's index (with `--join`, default: `SLURM_PROCID`, else
    /// `OMPI_COMM_WORLD_RANK`).
    #[arg(long)]
    agent: Option<usize>,
    /// Join the orchestrator waiting at this endpoint (`cpsgd run
    /// --external --listen …`) as an agent started by someone else (srun,
    /// mpirun): the plan, the agent's own data and its neighbours come
    /// from the orchestrator; zenoh carries everything.
    #[arg(long, value_name = "tcp/HOST:PORT", conflicts_with_all = ["config", "remove_run", "orchestrator", "zenoh_peers", "bench_payload", "seed"])]
    join: Option<String>,
    /// The run's iceoryx2 prefix.
    #[arg(long, required_unless_present_any = ["remove_run", "join"], default_value = "")]
    prefix: String,
    /// Remove every file of the run with this prefix on this host (what
    /// killed agents left behind), then exit.
    #[arg(long, conflicts_with_all = ["config", "agent"])]
    remove_run: Option<String>,
    /// How messages travel between agents.
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    transport: TransportKind,
    /// Benchmark mode: exchange messages of this many payload bytes, with
    /// no gradient and no codec, instead of running the experiments.
    #[arg(long)]
    bench_payload: Option<usize>,
    /// zenoh: the endpoint this agent listens on (`tcp/ADDRESS:PORT`).
    #[arg(long)]
    zenoh_listen: Option<String>,
    /// Send telemetry over zenoh to the orchestrator at this endpoint
    /// (default: iceoryx2, the orchestrator is on this host).
    #[arg(long)]
    orchestrator: Option<String>,
    /// zenoh: a neighbour reached over zenoh and its endpoint, as
    /// `AGENT=tcp/ADDRESS:PORT` (repeated); this agent dials those with a
    /// lower index, the others dial it.
    #[arg(long = "zenoh-peer", value_parser = parse_peer)]
    zenoh_peers: Vec<(usize, String)>,
    /// Run this seed instead of the config's (one of a run's several seeds).
    #[arg(long)]
    seed: Option<u64>,
    /// Credentials for zenoh across hosts (from stdin, or for an agent
    /// that joins from its environment): TLS when set.
    #[cfg(feature = "zenoh")]
    #[arg(skip)]
    tls: Option<Credentials>,
}

fn parse_peer(s: &str) -> Result<(usize, String), String> {
    let (a, e) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: expected AGENT=ENDPOINT"))?;
    let a = a
        .parse()
        .map_err(|_| format!("{s:?}: {a:?} is not an agent index"))?;
    Ok((a, e.to_string()))
}

/// The agent program with the given command line (program name first).
pub fn main_from<I, T>(argv: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    crate::setup_process();
    // zenoh's own log, when RUST_LOG asks for it (into the agent's log)
    #[cfg(feature = "zenoh")]
    ::zenoh::try_init_log_from_env();
    // (changed only by an agent that joins, which needs zenoh)
    #[cfg_attr(not(feature = "zenoh"), allow(unused_mut))]
    let mut args = Args::parse_from(argv);
    if let Some(flag) = needs_zenoh(&args).filter(|_| !crate::build::ZENOH) {
        eprintln!("cpsgd-node: {}", crate::build::zenoh_left_out(&flag));
        return ExitCode::from(2);
    }
    #[cfg(feature = "zenoh")]
    if let Some(endpoint) = args.join.clone() {
        return joined(&mut args, &endpoint);
    }
    if let Some(prefix) = &args.remove_run {
        if crate::transport::names::prefix_pid(prefix).is_none() {
            eprintln!("--remove-run {prefix:?}: not a cpsgd run prefix");
            return ExitCode::from(2);
        }
        let removed = crate::transport::cleanup::remove_run(prefix);
        println!("removed {} files", removed.len());
        return ExitCode::SUCCESS;
    }
    let Some(id) = args.agent else {
        eprintln!("--agent is required");
        return ExitCode::from(2);
    };
    signals::install();
    let control = Control::new();
    control.watch_stdin();
    let resolved = match &args.config {
        // a config file names every agent's files: read them as given
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))
            .and_then(|t| Config::parse(&t).map_err(|e| e.to_string()))
            .and_then(|mut c| {
                c.seed = args.seed.unwrap_or(c.seed);
                Plan::resolve(c).map_err(|e| e.to_string())
            }),
        // the orchestrator sends the config and this agent's own data only
        None => control
            .wait_for_plan(PLAN_TIMEOUT)
            .map_err(|e| e.to_string())
            .and_then(|got| {
                #[cfg(feature = "zenoh")]
                {
                    args.tls = got
                        .credentials
                        .as_deref()
                        .map(Credentials::from_bytes)
                        .transpose()?;
                }
                own_plan(&got, id, args.seed)
            }),
    };
    let plan = match resolved {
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
    match run(&plan, id, &args, &control) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {id}: error: {e}");
            ExitCode::from(1)
        }
    }
}

/// The first flag of `args` that only zenoh runs, if any.
fn needs_zenoh(args: &Args) -> Option<String> {
    let transport = args
        .transport
        .over_zenoh()
        .then(|| format!("--transport {}", args.transport.name()));
    let flags = [
        (args.join.is_some(), "--join"),
        (args.zenoh_listen.is_some(), "--zenoh-listen"),
        (!args.zenoh_peers.is_empty(), "--zenoh-peer"),
        (args.orchestrator.is_some(), "--orchestrator"),
    ];
    let flag = flags.into_iter().find(|(given, _)| *given);
    flag.map(|(_, f)| f.to_string()).or(transport)
}

/// The environment variables that give a process its rank under a
/// cluster's launcher, in the order they are consulted.
#[cfg(feature = "zenoh")]
const RANK_VARIABLES: [&str; 2] = ["SLURM_PROCID", "OMPI_COMM_WORLD_RANK"];

/// The index of an agent that joins: `--agent`, else the first rank
/// variable set (`env` reads one).
#[cfg(feature = "zenoh")]
fn agent_index(
    given: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<usize, String> {
    if let Some(i) = given {
        return Ok(i);
    }
    for var in RANK_VARIABLES {
        if let Some(v) = env(var) {
            return v
                .trim()
                .parse()
                .map_err(|_| format!("{var}={v:?} is not an agent index"));
        }
    }
    Err(format!(
        "no agent index: give --agent N, or start it under srun or mpirun ({} is read)",
        RANK_VARIABLES.join(" or ")
    ))
}

/// How long an agent that joins waits for the orchestrator to admit it
/// (it waits for every agent of the run to join).
#[cfg(feature = "zenoh")]
const JOIN_TIMEOUT: Duration = Duration::from_secs(600);

/// `cpsgd-node --join ENDPOINT`: asks the orchestrator there for this
/// agent's plan, data and neighbours, then runs as an agent the
/// orchestrator started, over zenoh.
#[cfg(feature = "zenoh")]
fn joined(args: &mut Args, endpoint: &str) -> ExitCode {
    use crate::control;
    let id = match agent_index(args.agent, &|v| std::env::var(v).ok()) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("cpsgd-node --join: {e}");
            return ExitCode::from(2);
        }
    };
    signals::install();
    let hold = Control::new();
    let tls = match Credentials::from_env(id, &|v| std::env::var(v).ok()) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("agent {id}: {e}");
            return ExitCode::from(2);
        }
    };
    let listen = match &args.zenoh_listen {
        Some(l) => l.clone(),
        None => match zenoh_session::endpoint_towards(endpoint) {
            Ok(l) => l,
            Err(e) => {
                eprintln!(
                    "agent {id}: --join {endpoint}: {e}; give --zenoh-listen tcp/ADDRESS:PORT"
                );
                return ExitCode::from(2);
            }
        },
    };
    let frames = match crate::transport::join::join(
        endpoint,
        id,
        &listen,
        tls.as_ref(),
        JOIN_TIMEOUT,
        hold.stop(),
    ) {
        Ok(f) => f,
        Err(crate::transport::join::JoinError::Refused(why)) => {
            eprintln!("agent {id}: the orchestrator at {endpoint} refused it: {why}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("agent {id}: error: {e}");
            return ExitCode::from(1);
        }
    };
    let mut got = control::Received::default();
    let (mut prefix, mut peers) = (None, Vec::new());
    for (tag, payload) in frames {
        let text = String::from_utf8(payload.clone()).ok();
        match tag {
            control::PREFIX => prefix = text,
            control::PEER => match text.as_deref().map(parse_peer) {
                Some(Ok(p)) => peers.push(p),
                _ => {
                    eprintln!("agent {id}: the orchestrator sent a bad neighbour endpoint");
                    return ExitCode::from(1);
                }
            },
            control::DATA => got.data = Some(payload),
            control::X0 => got.x0 = Some(payload),
            control::PLAN => got.plan = Some(payload),
            _ => {}
        }
    }
    let (Some(prefix), true) = (prefix, got.plan.is_some()) else {
        eprintln!("agent {id}: the orchestrator's answer has no prefix or no plan");
        return ExitCode::from(1);
    };
    let plan = match own_plan(&got, id, None) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("agent {id}: bad config: {e}");
            return ExitCode::from(2);
        }
    };
    args.agent = Some(id);
    args.prefix = prefix;
    args.transport = TransportKind::Zenoh;
    args.zenoh_peers = peers;
    args.zenoh_listen = Some(listen);
    args.tls = tls;
    args.orchestrator = Some(endpoint.to_string());
    match run(&plan, id, args, &hold) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {id}: error: {e}");
            ExitCode::from(1)
        }
    }
}

/// The plan of agent `id` from what the orchestrator sent: the config,
/// and the agent's own samples and initial point when it reads files;
/// `seed` replaces the config's.
fn own_plan(got: &crate::control::Received, id: usize, seed: Option<u64>) -> Result<Plan, String> {
    fn utf8<'a>(b: &'a Option<Vec<u8>>, what: &str) -> Result<Option<&'a str>, String> {
        b.as_deref()
            .map(|b| std::str::from_utf8(b).map_err(|_| format!("the {what} is not UTF-8")))
            .transpose()
    }
    let text = utf8(&got.plan, "plan")?.unwrap_or("");
    let inputs = AgentInputs {
        data: utf8(&got.data, "data")?,
        x0: utf8(&got.x0, "initial point")?,
    };
    let mut config = Config::parse(text).map_err(|e| e.to_string())?;
    config.seed = seed.unwrap_or(config.seed);
    Plan::resolve_agent(config, id, inputs).map_err(|e| e.to_string())
}

/// How long an agent waits for its plan on stdin.
const PLAN_TIMEOUT: Duration = Duration::from_secs(120);

/// After the last experiment an agent stays, its ports open, until the
/// orchestrator releases it, so neighbours can still read its last messages.
/// The hold closing requests a stop, as a signal does: either ends it.
fn wait_for_release(control: &Control) {
    let start = Instant::now();
    while !control.stop().requested() && start.elapsed() < Duration::from_secs(600) {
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
    control: &Control,
    transport: &mut T,
    telemetry: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let r = match (fault.filter(|f| !f.kind.in_telemetry()), bench) {
        (Some(f), _) => {
            let mut faulty = Faulty::new(transport, f);
            runtime::run(plan, id, control, &mut faulty, telemetry)
        }
        (None, Some(n)) => crate::exchange::run(plan, id, n, control, transport, telemetry),
        (None, None) => runtime::run(plan, id, control, transport, telemetry),
    };
    if r.is_ok() {
        wait_for_release(control);
    }
    r
}

/// The largest payload any experiment (or the benchmark) sends.
pub(crate) fn max_payload(plan: &Plan, bench: Option<usize>) -> Result<usize, NodeError> {
    let d = plan.problem.dim;
    Ok(plan
        .experiments
        .iter()
        .map(|e| {
            e.message_size(d, plan.config.wire_float)
                .map(|size| size.payload_bytes)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(NodeError::Setup)?
        .into_iter()
        .max()
        .unwrap_or(1)
        .max(bench.unwrap_or(0)))
}

/// What an agent's zenoh session receives at most: a neighbour's largest
/// message, or the start signal (a clock delta per agent).
#[cfg(feature = "zenoh")]
fn receiving(plan: &Plan, max_payload: usize) -> zenoh_session::Options {
    let message = shared::wire::HEADER_LEN + max_payload;
    let go = crate::control::frame(crate::control::GO, &vec![0; 12 * plan.agents()]).len();
    zenoh_session::Options::receiving(message.max(go))
}

/// Which neighbours this agent reaches over zenoh, and the endpoints it
/// dials (its neighbours of lower index among them).
fn zenoh_layout(
    plan: &Plan,
    id: usize,
    args: &Args,
) -> Result<(Vec<usize>, Vec<String>), NodeError> {
    let nb = plan.graph.neighbors(id);
    let remote: Vec<usize> = match args.transport {
        TransportKind::Zenoh => nb.to_vec(),
        TransportKind::Auto => nb
            .iter()
            .copied()
            .filter(|j| args.zenoh_peers.iter().any(|(a, _)| a == j))
            .collect(),
        TransportKind::Iceoryx2 | TransportKind::Uds => Vec::new(),
    };
    let mut dial = Vec::new();
    for &j in remote.iter().filter(|&&j| j < id) {
        let e = args
            .zenoh_peers
            .iter()
            .find(|(a, _)| *a == j)
            .map(|(_, e)| e.clone())
            .ok_or(NodeError::NoZenohPeer(j))?;
        dial.push(e);
    }
    Ok((remote, dial))
}

/// An agent's iceoryx2 node.
type IoxNode = iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>;

/// What every part of an agent's set-up reads.
struct Setup<'a> {
    plan: &'a Plan,
    id: usize,
    args: &'a Args,
    control: &'a Control,
    fault: Option<Fault>,
    max_payload: usize,
    /// The neighbours reached over zenoh.
    remote: Vec<usize>,
    /// The neighbours reached over iceoryx2 (or Unix sockets).
    local: Vec<usize>,
}

fn run(plan: &Plan, id: usize, args: &Args, control: &Control) -> Result<(), NodeError> {
    let (remote, dial) = zenoh_layout(plan, id, args)?;
    let local = (plan.graph.neighbors(id).iter().copied())
        .filter(|j| !remote.contains(j))
        .collect();
    let setup = Setup {
        plan,
        id,
        args,
        control,
        fault: Fault::from_env(id).map_err(NodeError::Fault)?,
        max_payload: max_payload(plan, args.bench_payload)?,
        remote,
        local,
    };
    let zenoh = ZenohSide::open(&setup, dial)?;
    let node = iox_node(&setup)?;
    let mut telemetry = open_telemetry(&setup, zenoh.session.as_ref(), node.as_ref())?;
    let mut versioned = crate::telemetry::Versioned(telemetry.as_mut());
    let mut faulty;
    let telemetry: &mut dyn TelemetrySink =
        match setup.fault.and_then(|f| FaultySink::new(&mut versioned, f)) {
            Some(f) => {
                faulty = f;
                &mut faulty
            }
            None => &mut versioned,
        };
    let result = exchange(&setup, node.as_ref(), zenoh.session.as_ref(), telemetry);
    if let Err(e) = &result {
        report_failure(telemetry, id, e);
    }
    zenoh.close();
    result
}

fn wait_strategy(plan: &Plan) -> WaitStrategy {
    match plan.config.runtime.wait {
        WaitKind::Block => WaitStrategy::Block,
        WaitKind::Spin => WaitStrategy::Spin,
        WaitKind::SpinThenBlock => {
            WaitStrategy::SpinThenBlock(Duration::from_micros(plan.config.runtime.spin_us))
        }
    }
}

/// The agent's zenoh session, when a neighbour or the orchestrator is
/// reached over it, and what lives on it for the whole run.
struct ZenohSide {
    session: Option<zenoh_session::Session>,
    /// A test's trespasser, the orchestrator's control watch and the
    /// clock server, as the run needs them.
    #[cfg(feature = "zenoh")]
    _on_it: (
        Option<crate::transport::trespass::Trespass>,
        Option<crate::transport::join::ControlWatch>,
        Option<crate::transport::clock_zenoh::ClockServer>,
    ),
}

impl ZenohSide {
    /// Opens the session (dialling `dial` and the orchestrator) and what
    /// lives on it; none without a remote neighbour or orchestrator.
    #[cfg(feature = "zenoh")]
    fn open(setup: &Setup, mut dial: Vec<String>) -> Result<Self, NodeError> {
        let Setup { plan, id, args, .. } = *setup;
        if setup.remote.is_empty() && args.orchestrator.is_none() {
            return Ok(Self {
                session: None,
                _on_it: (None, None, None),
            });
        }
        let listen: Vec<String> = args.zenoh_listen.iter().cloned().collect();
        if !setup.remote.is_empty() && listen.is_empty() {
            return Err(NodeError::NoZenohListen);
        }
        dial.extend(args.orchestrator.iter().cloned());
        let options = receiving(plan, setup.max_payload)
            .with_tls(args.tls.clone(), Some((&args.prefix, plan.agents())));
        let s = zenoh_session::open(&listen, &dial, &options)?;
        let prefix = args.prefix.as_str();
        let trespass = match setup.fault.map(|f| f.kind) {
            Some(crate::fault::Kind::Trespass) => Some(
                crate::transport::trespass::Trespass::start(&s, prefix, id, plan.agents(), |i| {
                    plan.graph.neighbors(i).to_vec()
                })?,
            ),
            _ => None,
        };
        // an agent that joined hears from the orchestrator over zenoh; the
        // watch is declared before anything is sent, so it is known to the
        // orchestrator by the time this agent reports ready
        let watch = match args.join {
            Some(_) => Some(crate::transport::join::ControlWatch::open(
                &s,
                prefix,
                id,
                setup.control,
            )?),
            None => None,
        };
        // on another host than the orchestrator: answer its clock queries
        // (declared before ready is reported, like the watch)
        let clock = match args.orchestrator {
            Some(_) => Some(crate::transport::clock_zenoh::ClockServer::open(
                &s, prefix, id,
            )?),
            None => None,
        };
        Ok(Self {
            session: Some(s),
            _on_it: (trespass, watch, clock),
        })
    }

    /// Without zenoh, what would need a session was refused at the start
    /// (`needs_zenoh`): no neighbour is remote, none is dialled.
    #[cfg(not(feature = "zenoh"))]
    fn open(setup: &Setup, dial: Vec<String>) -> Result<Self, NodeError> {
        debug_assert!(setup.remote.is_empty() && dial.is_empty());
        Ok(Self { session: None })
    }

    /// A graceful close delivers what is queued (a failure notice, the
    /// last telemetry) and tells the peers at once.
    fn close(self) {
        if let Some(s) = self.session {
            zenoh_session::close(s);
        }
    }
}

/// The agent's iceoryx2 node, when a neighbour or the orchestrator is
/// reached over iceoryx2.
fn iox_node(setup: &Setup) -> Result<Option<IoxNode>, NodeError> {
    let (kind, args) = (setup.args.transport, setup.args);
    let needs_iox = kind == TransportKind::Iceoryx2
        || (kind == TransportKind::Auto && !setup.local.is_empty())
        || args.orchestrator.is_none();
    if !needs_iox {
        return Ok(None);
    }
    let cfg = iox::config(&args.prefix)?;
    Ok(Some(iox::node(&cfg, &format!("agent{}", setup.id))?))
}

/// Telemetry to the orchestrator: over zenoh when it is on another host,
/// else over iceoryx2.
fn open_telemetry(
    setup: &Setup,
    session: Option<&zenoh_session::Session>,
    node: Option<&IoxNode>,
) -> Result<Box<dyn TelemetrySink>, NodeError> {
    let (plan, stop) = (setup.plan, setup.control.stop());
    match (session, node) {
        #[cfg(feature = "zenoh")]
        (Some(s), _) if setup.args.orchestrator.is_some() => Ok(Box::new(ZenohTelemetry::open(
            s,
            &setup.args.prefix,
            setup.id,
            stop,
        )?)),
        (_, Some(n)) => Ok(Box::new(IoxTelemetry::open(
            n,
            plan.agents(),
            crate::telemetry::max_sample_len(plan.problem.dim),
            stop,
        )?)),
        _ => Err(NodeError::NoOrchestrator),
    }
}

/// Opens the transport to the neighbours and runs the rounds over it.
fn exchange(
    setup: &Setup,
    node: Option<&IoxNode>,
    session: Option<&zenoh_session::Session>,
    telemetry: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let Setup {
        plan,
        id,
        args,
        control,
        fault,
        max_payload,
        ..
    } = *setup;
    let (prefix, bench, stop) = (args.prefix.as_str(), args.bench_payload, control.stop());
    let local = &setup.local;
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let yield_core = plan.agents() > cores;
    let buffer = crate::transport::names::outbox_buffer(plan);
    match (args.transport, node, session) {
        (TransportKind::Uds, _, _) => {
            let mut transport = UdsTransport::open(prefix, &plan.graph, id, max_payload, stop)?;
            drive(plan, id, bench, fault, control, &mut transport, telemetry)
        }
        #[cfg(feature = "zenoh")]
        (TransportKind::Auto, Some(node), Some(s))
            if !setup.remote.is_empty() && !local.is_empty() =>
        {
            let remote = &setup.remote;
            let ports = IoxPorts::open(node, &plan.graph, id, local, max_payload, buffer, stop)?;
            let zen = ZenohTransport::open(s, prefix, id, remote, buffer, stop)?;
            let routes = crate::transport::mixed::routes(plan.graph.neighbors(id), remote);
            let iox_side = ports.transport(WaitStrategy::Block, yield_core)?;
            let mut transport = MixedTransport::new(iox_side, zen, routes);
            drive(plan, id, bench, fault, control, &mut transport, telemetry)
        }
        #[cfg(feature = "zenoh")]
        (TransportKind::Zenoh | TransportKind::Auto, _, Some(s)) if !setup.remote.is_empty() => {
            let remote = &setup.remote;
            let mut transport = ZenohTransport::open(s, prefix, id, remote, buffer, stop)?;
            drive(plan, id, bench, fault, control, &mut transport, telemetry)
        }
        (_, Some(node), _) => {
            let ports = IoxPorts::open(node, &plan.graph, id, local, max_payload, buffer, stop)?;
            let mut transport = ports.transport(wait_strategy(plan), yield_core)?;
            drive(plan, id, bench, fault, control, &mut transport, telemetry)
        }
        _ => Err(NodeError::NoTransport(id)),
    }
}

/// Tells the orchestrator why this agent failed (best effort: it also
/// reads our stderr). A timeout goes as data too, so the orchestrator can
/// tell whom every agent waited for without reading text.
fn report_failure(telemetry: &mut dyn TelemetrySink, id: usize, e: &NodeError) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_flags_zenoh_runs_need_zenoh() {
        let needs = |a: &[&str]| {
            let argv = ["cpsgd-node"].iter().chain(a).copied();
            needs_zenoh(&Args::parse_from(argv))
        };
        let agent = ["--prefix", "cpsgd_1_", "--agent", "0"];
        assert_eq!(needs(&agent), None);
        assert_eq!(needs(&[&agent[..], &["--transport", "uds"]].concat()), None);
        assert_eq!(
            needs(&[&agent[..], &["--transport", "auto"]].concat()).as_deref(),
            Some("--transport auto")
        );
        assert_eq!(
            needs(&[&agent[..], &["--zenoh-peer", "1=tcp/10.0.0.2:7447"]].concat()).as_deref(),
            Some("--zenoh-peer")
        );
        assert_eq!(
            needs(&["--join", "tcp/10.0.0.1:7447"]).as_deref(),
            Some("--join")
        );
    }

    #[cfg(feature = "zenoh")]
    #[test]
    fn a_joining_agent_takes_its_index_from_the_flag_then_the_launcher() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let both = env(&[("SLURM_PROCID", "3"), ("OMPI_COMM_WORLD_RANK", "5")]);
        assert_eq!(agent_index(Some(1), &both), Ok(1));
        assert_eq!(agent_index(None, &both), Ok(3));
        assert_eq!(
            agent_index(None, &env(&[("OMPI_COMM_WORLD_RANK", "5")])),
            Ok(5)
        );
        let none = agent_index(None, &env(&[])).unwrap_err();
        assert!(
            none.contains("--agent") && none.contains("SLURM_PROCID"),
            "{none}"
        );
        let bad = agent_index(None, &env(&[("SLURM_PROCID", "x")])).unwrap_err();
        assert!(bad.contains("SLURM_PROCID=\"x\""), "{bad}");
    }
}
