//! Agents started by someone else (`cpsgd run --external`): the
//! orchestrator starts none, waits for `n` agents to join it over zenoh
//! (`cpsgd-node --join`), answers each with its plan, its own data and its
//! neighbours' endpoints, then supervises them through their liveliness
//! tokens and sends their control frames over zenoh.

use super::spawn::{Exit, Fleet};
use anyhow::{Result, anyhow};
use node::protocol::frames as control;
use node::protocol::{Lobby, Members, Session};
use shared::config::Plan;
use std::path::Path;
use std::time::{Duration, Instant};

/// What an agent passes to `--join` to reach an orchestrator listening
/// on `listen`: the same, unless that is every address of this host.
fn join_endpoint(listen: &str) -> String {
    match listen
        .strip_prefix("tcp/")
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok())
    {
        Some(a) if a.ip().is_unspecified() => format!("tcp/<this host's address>:{}", a.port()),
        _ => listen.to_string(),
    }
}

/// How to wait for the agents.
#[derive(Debug)]
pub struct Waiting<'a> {
    /// The endpoint the orchestrator listens on.
    pub listen: &'a str,
    /// The run's prefix.
    pub prefix: &'a str,
    /// How long every agent has to join.
    pub limit: Duration,
    /// The run's logs folder (the roster goes there).
    pub logs: &'a Path,
    /// Say what the run waits for.
    pub announce: bool,
    /// The orchestrator's stop token.
    pub stop: crate::stop::StopToken,
}

/// The agents that joined a run.
#[derive(Debug)]
pub struct Joined {
    members: Members,
    endpoints: Vec<String>,
    exits: Vec<Option<Exit>>,
    released: bool,
}

impl Joined {
    /// Waits (up to `how.limit`, or a stop request) until every agent of
    /// `plan` has joined on `session`, then answers each: the prefix, its
    /// neighbours' endpoints, then `share(i)` (its own data and plan).
    pub fn admit(
        session: &Session,
        plan: &Plan,
        share: &dyn Fn(usize) -> Vec<u8>,
        how: &Waiting<'_>,
    ) -> Result<Self> {
        let n = plan.agents();
        let e = |e: node::protocol::TransportError| anyhow!("{e}");
        // watched before anyone is admitted, so no token is missed
        let members = Members::watch(session, how.prefix, n).map_err(e)?;
        let mut lobby = Lobby::open(session, n).map_err(e)?;
        if how.announce {
            eprintln!(
                "waiting for {n} agents to join at {}: start each with `cpsgd-node --join {}` (its index from --agent, SLURM_PROCID or OMPI_COMM_WORLD_RANK)",
                how.listen,
                join_endpoint(how.listen)
            );
        }
        let start = Instant::now();
        while !lobby.full() {
            for i in lobby.poll() {
                tracing::info!(agent = i, "an agent joined");
            }
            for why in lobby.refusals() {
                eprintln!("warning: refused an agent: {why}");
            }
            // a stale binary on the cluster: the run cannot be what was asked
            if let Some(m) = lobby.mismatch() {
                lobby.turn_away("the orchestrator stopped: an agent of another build joined");
                return Err(anyhow::Error::new(m));
            }
            if lobby.full() {
                break;
            }
            let missing = || -> Vec<usize> {
                let j = lobby.joined();
                (0..n).filter(|&i| j[i].is_none()).collect()
            };
            if how.stop.requested() {
                let m = missing();
                lobby.turn_away("the orchestrator was stopped");
                anyhow::bail!("interrupted while agent(s) {m:?} had not joined");
            }
            if start.elapsed() > how.limit {
                let m = missing();
                let why = format!(
                    "agent(s) {m:?} never joined within {:?} (the orchestrator listened on {})",
                    how.limit, how.listen
                );
                lobby.turn_away(&why);
                anyhow::bail!("{why}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let endpoints: Vec<String> = lobby.joined().into_iter().flatten().collect();
        let mut roster = format!(
            "prefix {}\norchestrator {}\n",
            how.prefix,
            std::process::id()
        );
        for (i, ep) in endpoints.iter().enumerate() {
            roster += &format!("agent {i} joined from {ep}\n");
        }
        std::fs::create_dir_all(how.logs)
            .and_then(|()| std::fs::write(how.logs.join("agents.txt"), roster))
            .map_err(|err| anyhow!("cannot write {}: {err}", how.logs.display()))?;
        lobby
            .admit(&|i| {
                let mut out = control::frame(control::PREFIX, how.prefix.as_bytes());
                for &j in plan.graph.neighbors(i) {
                    let peer = format!("{j}={}", endpoints[j]);
                    out.extend_from_slice(&control::frame(control::PEER, peer.as_bytes()));
                }
                out.extend_from_slice(&share(i));
                out
            })
            .map_err(e)?;
        tracing::info!(agents = n, "every agent joined");
        Ok(Self {
            members,
            endpoints,
            exits: vec![None; n],
            released: false,
        })
    }

    fn send_all(&mut self, tag: u8, payload: &dyn Fn(usize) -> Vec<u8>) {
        for i in 0..self.exits.len() {
            if self.exits[i].is_none()
                && let Err(e) = self.members.send(i, tag, &payload(i))
            {
                tracing::warn!(agent = i, "{e}");
            }
        }
    }

    /// Per agent, the host it is on as far as clocks go: agents that
    /// listen on the same address share a host.
    pub fn hosts(&self) -> Vec<String> {
        self.endpoints
            .iter()
            .map(|e| {
                let addr = e.strip_prefix("tcp/").unwrap_or(e);
                addr.rsplit_once(':').map_or(addr, |(ip, _)| ip).to_string()
            })
            .collect()
    }
}

impl Fleet for Joined {
    fn poll(&mut self) -> Vec<(usize, Exit)> {
        let mut out = Vec::new();
        for i in self.members.gone() {
            if self.exits[i].is_none() {
                self.exits[i] = Some(Exit::Left);
                out.push((i, Exit::Left));
            }
        }
        out
    }

    fn running(&self) -> Vec<usize> {
        (0..self.exits.len())
            .filter(|&i| self.exits[i].is_none())
            .collect()
    }

    fn go(&mut self, payload: &dyn Fn(usize) -> Vec<u8>) {
        self.send_all(control::GO, payload);
    }

    fn release(&mut self) {
        if !self.released {
            self.released = true;
            self.send_all(control::END, &|_| Vec::new());
        }
    }

    fn wait_all(&mut self, limit: Duration) -> bool {
        let start = Instant::now();
        loop {
            self.poll();
            if self.exits.iter().all(Option::is_some) {
                return true;
            }
            if start.elapsed() > limit {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn stop(&mut self, grace: Duration) {
        self.release();
        if !self.wait_all(grace) {
            // their launcher owns them; they stop on their own once they
            // see the end of the hold or the orchestrator gone
            tracing::warn!(agents = ?self.running(), "agents that joined are still running");
        }
    }

    fn who(&self, i: usize) -> String {
        format!("joined from {}", self.endpoints[i])
    }

    fn stderr_tail(&self, _: usize, _: usize) -> String {
        String::new()
    }

    fn local_pid(&self, _: usize) -> Option<u32> {
        None
    }
}
