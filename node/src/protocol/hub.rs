//! The orchestrator's end of the telemetry: one iceoryx2 subscriber for
//! the agents on its host and, when some agent is on another host or
//! joins, a zenoh session listening for the others. [`Hub`] owns both and
//! drains them as one.

use super::Credentials;
use crate::telemetry::{Collector, Collectors};
use crate::transport::telemetry_iox::IoxCollector;
use crate::transport::zenoh_session::{self, Session};
use crate::transport::{TransportError, cleanup, iox};
use shared::telemetry::Head;
use std::time::Instant;

/// Where the orchestrator listens for telemetry over zenoh, and how.
#[derive(Debug, Clone, Copy)]
pub struct Listen<'a> {
    /// `tcp/ADDRESS:PORT`.
    pub endpoint: &'a str,
    /// The orchestrator's credentials: TLS and the run's access control
    /// (none: plain TCP).
    pub tls: Option<&'a Credentials>,
}

/// The orchestrator's end of a run's telemetry.
pub struct Hub {
    // the collectors before the session and the node they read from
    collectors: Collectors,
    session: Option<Session>,
    _node: iox::IoxNode,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Hub({:?}, zenoh: {})",
            self.collectors,
            self.session.is_some()
        )
    }
}

impl Hub {
    /// Opens the telemetry of run `prefix` for `agents` agents of a
    /// problem of dimension `dim`: over iceoryx2 (the run's files made
    /// owner-only), and over zenoh on `listen` when given.
    pub fn open(
        prefix: &str,
        (agents, dim): (usize, usize),
        listen: Option<Listen<'_>>,
    ) -> Result<Self, TransportError> {
        let node = iox::node(&iox::orchestrator_config(prefix)?, "orchestrator")?;
        cleanup::restrict_permissions(prefix);
        let mut collectors = Collectors(vec![Box::new(IoxCollector::create(&node, agents)?)]);
        let session = match listen {
            Some(l) => Some(listen_over_zenoh(
                l,
                prefix,
                (agents, dim),
                &mut collectors,
            )?),
            None => None,
        };
        Ok(Self {
            collectors,
            session,
            _node: node,
        })
    }

    /// Hands queued messages to `f`, oldest first per agent, until none
    /// is queued or `until` has passed; returns how many.
    pub fn drain(
        &mut self,
        until: Instant,
        f: &mut dyn FnMut(Head, &[u8]),
    ) -> Result<usize, TransportError> {
        self.collectors.drain(until, f)
    }

    /// Stops reading telemetry (what is still queued is dropped).
    pub fn stop_collecting(&mut self) {
        self.collectors.0.clear();
    }

    /// A handle to the zenoh session, when it listens (a clone: the
    /// session closes with the hub).
    pub fn session(&self) -> Option<Session> {
        self.session.clone()
    }
}

impl Drop for Hub {
    /// Closes the zenoh session gracefully: agents see the orchestrator
    /// gone at once.
    fn drop(&mut self) {
        self.collectors.0.clear();
        if let Some(s) = self.session.take() {
            zenoh_session::close(s);
        }
    }
}

/// Listens on `l` for the telemetry of the agents on other hosts, or
/// that join, bounded by the run's agents and dimension; with TLS the
/// session enforces the run's access control.
#[cfg(feature = "zenoh")]
fn listen_over_zenoh(
    l: Listen<'_>,
    prefix: &str,
    (agents, dim): (usize, usize),
    collectors: &mut Collectors,
) -> Result<Session, TransportError> {
    use crate::transport::telemetry_zenoh::{Bounds, ZenohCollector};
    let bounds = Bounds {
        agents,
        max_payload: shared::telemetry::max_sample_len(dim),
    };
    let options = zenoh_session::Options::receiving(bounds.max_payload)
        .with_tls(l.tls.cloned(), Some((prefix, agents)));
    let s = zenoh_session::open(&[l.endpoint.to_string()], &[], &options)?;
    collectors
        .0
        .push(Box::new(ZenohCollector::create(&s, prefix, bounds)?));
    Ok(s)
}

/// Without zenoh no agent is on another host or joins: what would need
/// this is refused with the command line, and here again.
#[cfg(not(feature = "zenoh"))]
fn listen_over_zenoh(
    _l: Listen<'_>,
    _prefix: &str,
    _shape: (usize, usize),
    _collectors: &mut Collectors,
) -> Result<Session, TransportError> {
    Err(TransportError::refused(
        "agents on other hosts",
        crate::build::zenoh_left_out("agents on other hosts"),
    ))
}
