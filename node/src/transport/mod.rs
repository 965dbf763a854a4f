//! How messages move between agents. The round loop is generic over
//! [`Transport`]; only the modules below name a transport's types.

pub mod cleanup;
pub mod iox;
pub mod names;
pub mod telemetry_iox;

use shared::wire::MessageHeader;
use std::time::Duration;
use thiserror::Error;

/// A received message, still in the transport's buffer (zero-copy).
pub trait Inbound {
    /// Its header.
    fn header(&self) -> MessageHeader;
    /// Its payload bytes.
    fn payload(&self) -> &[u8];
}

/// A failure of the transport itself.
#[derive(Debug, Error)]
#[error("{0}")]
pub struct TransportError(pub String);

impl TransportError {
    /// Wraps any displayable error with what was being done.
    pub fn new(what: &str, e: impl std::fmt::Debug) -> Self {
        Self(format!("{what}: {e:?}"))
    }
}

/// One agent's links to its neighbours.
pub trait Transport {
    /// A received message.
    type Msg: Inbound;

    /// Blocks until every neighbour is connected to this agent's outbox and
    /// this agent to theirs, or `timeout` passes. Nothing is sent before.
    fn connect(&mut self, timeout: Duration) -> Result<(), TransportError>;

    /// Sends one message of `len` payload bytes; `fill` writes the payload
    /// straight into the outgoing buffer. The transport stamps
    /// `send_time_ns` just before publishing. When `fill` fails, nothing is
    /// sent and its error is returned inside `Ok`.
    fn send<E>(
        &mut self,
        header: MessageHeader,
        len: usize,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError>;

    /// The next message from neighbour `slot`, if one has arrived.
    fn try_receive(&mut self, slot: usize) -> Result<Option<Self::Msg>, TransportError>;

    /// Waits until a neighbour whose slot is not yet in `have` may have
    /// sent something, or `timeout` passes.
    fn wait(&mut self, have: &[bool], timeout: Duration) -> Result<(), TransportError>;
}
