//! The protocol between a run's orchestrator and its agents, as the
//! orchestrator uses it: the control frames it sends, the names and
//! prefixes of a run, the endpoints agents listen on, and the
//! orchestrator's end of each channel — the telemetry it reads
//! ([`Hub`]), the join lobby and the members' liveliness ([`Lobby`],
//! [`Members`]), the clock exchange ([`clock`]) and the cleanup of a
//! run's files ([`cleanup`]). The agents' ends are this crate's own
//! (`agent_main` and the round loop); nothing here names an iceoryx2 or
//! zenoh type the caller must handle.

pub mod cleanup;
#[cfg(feature = "zenoh")]
pub mod clock;
pub mod endpoints;
pub mod frames;
mod hub;
pub mod observer;

pub use crate::transport::{TransportError, TransportKind};
pub use hub::{Hub, Listen};

#[cfg(feature = "zenoh")]
pub use crate::transport::access::{ORCHESTRATOR, agent_name};
#[cfg(feature = "zenoh")]
pub use crate::transport::join::{Lobby, Members};

/// The credentials of a zenoh session of a run over TLS: the run's
/// authority and a certificate with its key.
#[cfg(feature = "zenoh")]
pub use crate::transport::credentials::Credentials;

/// Without zenoh no session exists, nor its credentials: a value of this
/// type cannot exist.
#[cfg(not(feature = "zenoh"))]
#[derive(Debug, Clone)]
pub enum Credentials {}

/// A zenoh session of a run (with zenoh; without it, a type with no
/// values). The orchestrator only passes it on, to [`Lobby`],
/// [`Members`] and [`clock`].
pub use crate::transport::zenoh_session::Session;

/// A fresh prefix for a run of process `pid`: every file and key of the
/// run starts with it.
pub use crate::transport::names::new_prefix;

/// Telemetry samples an agent queues before it waits for the
/// orchestrator: a drain that hands over fewer is not behind.
pub use crate::transport::names::TELEMETRY_BUFFER;
