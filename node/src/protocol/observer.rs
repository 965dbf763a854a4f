//! Watching a run from outside with iceoryx2's tools: the run's iceoryx2
//! config as a file's text, read back, and an outside subscriber of an
//! agent's outbox (what `iox2 service subscribe` is).

use crate::transport::TransportError;
use crate::transport::iox::{self, IoxNode, OutboxSubscriber};
use shared::wire::MessageHeader;

/// Where a run folder keeps the iceoryx2 config of its prefix: `iox2`
/// started in `<run>/iceoryx2` reads `config/iceoryx2.toml`.
pub use crate::transport::names::{OBSERVER_CONFIG, OBSERVER_DIR};

/// The run's iceoryx2 config as a TOML file's text (everything default
/// but the prefix).
pub use crate::transport::iox::config_toml;

/// The prefix an iceoryx2 config file sets, read the way iceoryx2 reads it.
pub use crate::transport::iox::config_file_prefix;

/// An outside subscriber of one agent's outbox in run `prefix`, once
/// that outbox exists.
pub struct Observer {
    // the subscriber before its node: dropped first
    subscriber: Option<OutboxSubscriber>,
    node: IoxNode,
    agent: usize,
}

impl std::fmt::Debug for Observer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Observer({})", self.agent)
    }
}

impl Observer {
    /// An observer of agent `agent`'s outbox in run `prefix`, not yet
    /// subscribed.
    pub fn open(prefix: &str, agent: usize) -> Result<Self, TransportError> {
        Ok(Self {
            subscriber: None,
            node: iox::node(&iox::config(prefix)?, "observer")?,
            agent,
        })
    }

    /// Subscribes unless it has: whether it is subscribed (false until
    /// the outbox exists).
    pub fn attached(&mut self) -> bool {
        if self.subscriber.is_none() {
            self.subscriber = iox::observe(&self.node, self.agent);
        }
        self.subscriber.is_some()
    }

    /// The header of the next message queued, if any (none before it is
    /// attached).
    pub fn receive(&self) -> Result<Option<MessageHeader>, TransportError> {
        let Some(s) = &self.subscriber else {
            return Ok(None);
        };
        let m = s
            .receive()
            .map_err(|e| TransportError::refused("cannot receive", e))?;
        Ok(m.map(|m| (*m.user_header()).into()))
    }
}
