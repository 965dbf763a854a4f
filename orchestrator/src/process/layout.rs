//! Where each agent runs and how it reaches its neighbours and the
//! orchestrator: its launch prefix, its zenoh endpoint, the endpoints of
//! the neighbours it reaches over zenoh, and whether its telemetry goes
//! over zenoh (agents on other hosts) or iceoryx2 (this host).

use super::spawn::{AgentLaunch, Remote};
use anyhow::{Context as _, Result, anyhow};
use node::protocol::TransportKind;
use node::protocol::endpoints::{free_ports, tcp_endpoint};
use shared::graph::Graph;
use shared::hosts::{DEFAULT_PORT, Host, Hosts};
use std::net::IpAddr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The agents' launches, and the endpoint the orchestrator must listen on
/// for zenoh telemetry (when an agent is on another host).
#[derive(Debug)]
pub struct Layout {
    /// One per agent.
    pub launches: Vec<AgentLaunch>,
    /// `tcp/ADDRESS:PORT` of the orchestrator's zenoh session, if needed.
    pub orchestrator: Option<String>,
}

fn route_source(to: IpAddr) -> Result<IpAddr> {
    node::protocol::endpoints::route_source(to).map_err(|e| anyhow!("{e}"))
}

/// Lays out a run of `plane` over `graph` on `hosts` (none: every agent
/// on this host).
pub fn layout(graph: &Graph, plane: TransportKind, hosts: Option<&Hosts>) -> Result<Layout> {
    let n = graph.len();
    let mut launches = vec![AgentLaunch::default(); n];
    let uses_zenoh = matches!(plane, TransportKind::Zenoh | TransportKind::Auto);
    let Some(hosts) = hosts else {
        if plane == TransportKind::Zenoh {
            let ip = IpAddr::from([127, 0, 0, 1]);
            let ports = free_ports(ip, n).map_err(|e| anyhow!("{e}"))?;
            for (i, l) in launches.iter_mut().enumerate() {
                l.args
                    .push(format!("--zenoh-listen={}", tcp_endpoint(ip, ports[i])));
                for &j in graph.neighbors(i) {
                    l.args
                        .push(format!("--zenoh-peer={j}={}", tcp_endpoint(ip, ports[j])));
                }
            }
        }
        return Ok(Layout {
            launches,
            orchestrator: None,
        });
    };
    let remote = hosts.hosts.iter().filter(|h| !h.is_local()).count();
    if !uses_zenoh && (hosts.hosts.len() > 1 || remote > 0) {
        anyhow::bail!(
            "--transport {} cannot reach other hosts; use --transport zenoh or auto",
            if plane == TransportKind::Uds {
                "uds"
            } else {
                "iceoryx2"
            }
        );
    }
    // every agent's endpoint: the host's port range, or free ports here
    let mut endpoint = vec![String::new(); n];
    for h in &hosts.hosts {
        let ports: Vec<u16> = match (h.port, h.is_local()) {
            (Some(p), _) => (0..h.agents.len()).map(|k| p + k as u16).collect(),
            (None, true) => free_ports(h.address, h.agents.len())
                .map_err(|e| anyhow!("host {:?}: {e}", h.name))?,
            (None, false) => (0..h.agents.len())
                .map(|k| DEFAULT_PORT + k as u16)
                .collect(),
        };
        for (&a, p) in h.agents.iter().zip(ports) {
            endpoint[a] = tcp_endpoint(h.address, p);
        }
    }
    let orchestrator = if remote > 0 {
        let first = hosts
            .hosts
            .iter()
            .find(|h| !h.is_local())
            .expect("a remote host");
        let ip = match hosts.orchestrator {
            Some(ip) => ip,
            None => route_source(first.address).with_context(|| {
                format!(
                    "cannot tell this host's address towards host {:?}; set orchestrator in the hosts file",
                    first.name
                )
            })?,
        };
        let port =
            free_ports(ip, 1).map_err(|e| anyhow!("the orchestrator's address {ip}: {e}"))?[0];
        Some(tcp_endpoint(ip, port))
    } else {
        None
    };
    for (i, l) in launches.iter_mut().enumerate() {
        let h = hosts.host(i);
        l.wrapper = h.launch.clone();
        let zenoh_nb: Vec<usize> = graph
            .neighbors(i)
            .iter()
            .copied()
            .filter(|&j| plane == TransportKind::Zenoh || !hosts.same_host(i, j))
            .collect();
        if !zenoh_nb.is_empty() {
            l.args.push(format!("--zenoh-listen={}", endpoint[i]));
        }
        for j in zenoh_nb {
            l.args.push(format!("--zenoh-peer={j}={}", endpoint[j]));
        }
        if !h.is_local()
            && let Some(o) = &orchestrator
        {
            l.remote = Some(Remote {
                host: h.name.clone(),
                orchestrator: o.clone(),
            });
        }
    }
    Ok(Layout {
        launches,
        orchestrator,
    })
}

/// The command that runs the agent program on `host` with `args`.
fn on_host(host: &Host, bin: &Path, args: &[&str]) -> Command {
    let (first, rest) = host.launch.split_first().expect("a remote host");
    let mut c = Command::new(first);
    c.args(rest).arg(bin);
    if bin
        .file_name()
        .is_none_or(|n| n != super::spawn::AGENT_NAME)
    {
        c.arg(super::spawn::AGENT_ARG);
    }
    c.args(args);
    c
}

/// Runs `cmd` to its end within `limit`; its stdout, or why it failed.
fn run_bounded(mut cmd: Command, limit: Duration) -> std::result::Result<String, String> {
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {:?}: {e}", cmd.get_program()))?;
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(limit) {
        Ok(Ok(o)) if o.status.success() => Ok(String::from_utf8_lossy(&o.stdout).into_owned()),
        Ok(Ok(o)) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let line = err.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            Err(format!(
                "{}{}",
                super::spawn::describe(o.status),
                if line.is_empty() {
                    String::new()
                } else {
                    format!(": {}", line.trim())
                }
            ))
        }
        Ok(Err(e)) => Err(e.to_string()),
        Err(_) => {
            // SAFETY: killing the process we started.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            Err(format!("no answer within {limit:?}"))
        }
    }
}

/// Checks, before any agent starts, that every remote host's launch
/// prefix starts the agent program there (all hosts at once).
pub fn probe(hosts: &Hosts, bin: &Path, limit: Duration) -> Result<()> {
    let started = Instant::now();
    let results: Vec<(usize, std::result::Result<String, String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = hosts
            .hosts
            .iter()
            .enumerate()
            .filter(|(_, h)| !h.is_local())
            .map(|(k, h)| s.spawn(move || (k, run_bounded(on_host(h, bin, &["--version"]), limit))))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a probe thread"))
            .collect()
    });
    for (k, r) in results {
        let h = &hosts.hosts[k];
        match r {
            Err(why) => anyhow::bail!(
                "host {:?}: cannot start {} through {:?}: {why}",
                h.name,
                bin.display(),
                h.launch
            ),
            Ok(out) => {
                // `cpsgd-node VERSION`, as clap prints it
                let theirs = out
                    .trim()
                    .strip_prefix(super::spawn::AGENT_NAME)
                    .unwrap_or(&out);
                node::version::check(format!("host {:?}", h.name), theirs.trim().as_bytes())?;
            }
        }
    }
    tracing::debug!(
        seconds = started.elapsed().as_secs_f64(),
        "every host answered"
    );
    Ok(())
}

/// Removes the files of run `prefix` on every remote host (what agents
/// killed there may have left), all hosts at once; best effort.
pub fn clean_remote(hosts: &Hosts, bin: &Path, prefix: &str) {
    std::thread::scope(|s| {
        for h in hosts.hosts.iter().filter(|h| !h.is_local()) {
            s.spawn(move || {
                let r = run_bounded(
                    on_host(h, bin, &["--remove-run", prefix]),
                    Duration::from_secs(20),
                );
                if let Err(why) = r {
                    tracing::warn!(host = %h.name, "cannot clean up: {why}");
                }
            });
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hosts(text: &str, n: usize) -> Hosts {
        Hosts::resolve(&Hosts::parse(text).unwrap(), n).unwrap()
    }

    #[test]
    fn auto_uses_zenoh_only_across_hosts() {
        let g = Graph::ring(4).unwrap();
        let h = hosts(
            "orchestrator = \"127.0.0.1\"\n[[host]]\nname = \"a\"\nlaunch = [\"x\"]\naddress = \"10.1.0.1\"\nagents = [0, 1]\n[[host]]\nname = \"b\"\nlaunch = [\"y\"]\naddress = \"10.1.0.2\"\nagents = [2, 3]\nport = 9000\n",
            4,
        );
        let l = layout(&g, TransportKind::Auto, Some(&h)).unwrap();
        // ring 0-1-2-3-0: agent 1 reaches 2 over zenoh, 0 over iceoryx2
        let a1 = &l.launches[1];
        assert_eq!(a1.wrapper, vec!["x".to_string()]);
        assert!(
            a1.args
                .contains(&"--zenoh-listen=tcp/10.1.0.1:7448".to_string()),
            "{:?}",
            a1.args
        );
        assert!(
            a1.args
                .contains(&"--zenoh-peer=2=tcp/10.1.0.2:9000".to_string()),
            "{:?}",
            a1.args
        );
        assert!(!a1.args.iter().any(|a| a.starts_with("--zenoh-peer=0=")));
        let remote = a1.remote.as_ref().expect("agent 1 is on another host");
        assert_eq!(remote.host, "a");
        assert!(remote.orchestrator.starts_with("tcp/127.0.0.1:"));
        assert!(
            a1.command_args()
                .contains(&format!("--orchestrator={}", remote.orchestrator))
        );
        let z = layout(&g, TransportKind::Zenoh, Some(&h)).unwrap();
        assert!(
            z.launches[1]
                .args
                .iter()
                .any(|a| a.starts_with("--zenoh-peer=0="))
        );
        assert!(layout(&g, TransportKind::Iceoryx2, Some(&h)).is_err());
    }
}
