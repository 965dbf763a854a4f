//! What `cpsgd run`'s arguments become: the config's overrides and the
//! engine, its hosts and the endpoint agents join, each checked.

use crate::cli::{Engine as EngineKind, RunArgs, TransportKind};
use crate::command::Loaded;
use crate::engine::{Engine, InProcess, Processes};
use crate::failure::{CmdResult, Failure};
use shared::config::Plan;
use std::path::Path;

/// The engine the arguments ask for, its hosts file and `--external`
/// checked against `plan`.
pub(super) fn engine(args: &RunArgs, plan: &Plan) -> CmdResult<Box<dyn Engine>> {
    let hosts = match &args.hosts {
        Some(path) => Some(load_hosts(path, plan.agents(), args.transport)?),
        None => None,
    };
    let external = match (&args.listen, args.external) {
        (Some(listen), true) => Some(check_external(listen, args, plan)?),
        _ => None,
    };
    Ok(match args.engine {
        EngineKind::Processes => Box::new(Processes {
            transport: args.transport,
            hosts,
            external,
            insecure: args.insecure,
            clean_dead_runs: true,
            ..Processes::new(args.node_bin.as_deref())?
        }),
        EngineKind::InProcess => Box::new(InProcess),
    })
}

/// Checks what `--external --listen ENDPOINT` needs: the process engine
/// over zenoh, one seed (each seed runs its own agents, and the agents
/// that join are started once), an endpoint zenoh can listen on.
fn check_external(listen: &str, args: &RunArgs, plan: &Plan) -> CmdResult<String> {
    let usage = |m: String| Failure::Usage(anyhow::anyhow!("--external: {m}"));
    if args.engine != EngineKind::Processes {
        return Err(usage("runs on the process engine only".into()));
    }
    if args.transport != TransportKind::Zenoh {
        return Err(usage(format!(
            "agents that join talk over zenoh: add --transport zenoh (not {})",
            args.transport.name()
        )));
    }
    if plan.seeds().count() > 1 {
        return Err(usage(
            "runs one seed (report.seeds or --seeds asks for several): agents that join run one"
                .into(),
        ));
    }
    let addr = listen
        .strip_prefix("tcp/")
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok());
    if addr.is_none() {
        return Err(Failure::Usage(anyhow::anyhow!(
            "--listen {listen:?}: expected tcp/ADDRESS:PORT (an IP address, such as tcp/0.0.0.0:7447)"
        )));
    }
    Ok(listen.to_string())
}

/// Reads and checks a hosts file for a run of `agents` agents; a bad one
/// is bad usage, named by file and key.
fn load_hosts(
    path: &Path,
    agents: usize,
    transport: TransportKind,
) -> CmdResult<shared::hosts::Hosts> {
    use shared::hosts::Hosts;
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::Usage(anyhow::anyhow!(
            "hosts {}: cannot read it: {e}",
            path.display()
        ))
    })?;
    let hosts = Hosts::parse(&text)
        .and_then(|f| Hosts::resolve(&f, agents))
        .map_err(|e| Failure::Usage(anyhow::anyhow!("hosts {}: {e}", path.display())))?;
    let one_host = hosts.hosts.len() == 1 && hosts.hosts[0].is_local();
    if !one_host {
        crate::features::need_zenoh(&format!("hosts {}: a run on several hosts", path.display()))?;
    }
    if !one_host && matches!(transport, TransportKind::Iceoryx2 | TransportKind::Uds) {
        return Err(Failure::Usage(anyhow::anyhow!(
            "hosts {}: --transport {} cannot reach other hosts; use --transport zenoh or auto",
            path.display(),
            transport.name()
        )));
    }
    Ok(hosts)
}

pub(super) fn apply_overrides(loaded: &mut Loaded, args: &RunArgs) {
    if let Some(r) = args.rounds {
        loaded.config.rounds = r;
    }
    if let Some(s) = args.seed {
        loaded.config.seed = s;
    }
    if let Some(n) = args.seeds {
        loaded.config.report.seeds = Some(n);
    }
}
