//! Why an agent process stops early: the one error type of the round
//! loop, the exchange-only rounds and the gather both run.

use crate::control::ControlError;
use crate::stop::{Stop, StopCause};
use crate::transport::TransportError;
use shared::wire::ProtocolError;
use std::time::Duration;
use thiserror::Error;

/// Why an agent process stopped early.
#[derive(Debug, Error)]
pub enum NodeError {
    /// A neighbour sent something that breaks the protocol; it was not used.
    #[error(
        "protocol error: message from agent {sender} for experiment {experiment}, round {round}: {source}"
    )]
    Protocol {
        sender: usize,
        experiment: usize,
        round: u64,
        source: ProtocolError,
    },
    /// A neighbour did not send in time.
    #[error(
        "timed out after {waited:.1?} waiting for the round-{round} message of experiment {experiment} from agent(s) {missing:?}"
    )]
    Timeout {
        missing: Vec<usize>,
        experiment: usize,
        round: u64,
        waited: Duration,
    },
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    /// The orchestrator's hold gave nothing to run.
    #[error("{0}")]
    Control(#[from] ControlError),
    /// A stop was requested.
    #[error("stopped: {0}")]
    Stopped(StopCause),
    /// The agent could not be set up: shared's word on its experiment
    /// (compressor, message size).
    #[error(transparent)]
    Setup(shared::algorithm::SetupError),
    /// `CPSGD_FAULT` does not name a fault.
    #[error("{0}")]
    Fault(String),
    /// A neighbour over zenoh with no endpoint given for it.
    #[error("no --zenoh-peer for neighbour {0}")]
    NoZenohPeer(usize),
    /// Neighbours over zenoh, but no endpoint to listen on.
    #[error("zenoh neighbours need --zenoh-listen")]
    NoZenohListen,
    /// Neither iceoryx2 nor zenoh reaches the orchestrator.
    #[error("no way to reach the orchestrator")]
    NoOrchestrator,
    /// No transport reaches the agent's neighbours.
    #[error("agent {0} has no transport to its neighbours")]
    NoTransport(usize),
}

/// The error of a stop request, naming what asked.
pub(crate) fn stopped(stop: &Stop) -> NodeError {
    NodeError::Stopped(stop.cause())
}
