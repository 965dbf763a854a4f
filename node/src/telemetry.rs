//! Where an agent sends its telemetry. The messages and their formats are
//! shared's ([`shared::telemetry`]); this is the sending side.

use crate::transport::TransportError;
use shared::telemetry::{AgentStats, done_messages};
pub use shared::telemetry::{Head, Status, kind, max_sample_len, write_iterate, write_missing};

/// Where a node sends its telemetry.
pub trait TelemetrySink {
    /// Sends one message; `fill` writes `len` payload bytes in place.
    fn send(
        &mut self,
        head: Head,
        len: usize,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<(), TransportError>;

    /// Waits until the orchestrator is connected.
    fn connect(&mut self, timeout: std::time::Duration) -> Result<(), TransportError>;
}

/// Puts this build's version ([`crate::version::VERSION`]) into a READY
/// sent without a payload, whichever loop sends it: the orchestrator
/// refuses an agent of another build before round 0.
pub struct Versioned<'a>(pub &'a mut dyn TelemetrySink);

impl std::fmt::Debug for Versioned<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Versioned")
    }
}

impl TelemetrySink for Versioned<'_> {
    fn send(
        &mut self,
        head: Head,
        len: usize,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<(), TransportError> {
        if head.kind != kind::READY || len != 0 {
            return self.0.send(head, len, fill);
        }
        let v = crate::version::VERSION.as_bytes();
        self.0.send(head, v.len(), &mut |o| o.copy_from_slice(v))
    }

    fn connect(&mut self, timeout: std::time::Duration) -> Result<(), TransportError> {
        self.0.connect(timeout)
    }
}

/// The orchestrator's end: where it reads what agents sent (iceoryx2 for
/// agents on its host, zenoh for the others).
pub trait Collector {
    /// Hands queued messages to `f`, oldest first per agent, until none is
    /// queued or `until` has passed; returns how many.
    fn drain(
        &mut self,
        until: std::time::Instant,
        f: &mut dyn FnMut(Head, &[u8]),
    ) -> Result<usize, TransportError>;
}

/// Several collectors drained as one.
#[derive(Default)]
pub struct Collectors(pub Vec<Box<dyn Collector>>);

impl std::fmt::Debug for Collectors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Collectors({})", self.0.len())
    }
}

impl Collector for Collectors {
    fn drain(
        &mut self,
        until: std::time::Instant,
        f: &mut dyn FnMut(Head, &[u8]),
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        for c in self.0.iter_mut() {
            n += c.drain(until, f)?;
        }
        Ok(n)
    }
}

/// Sends the statistics of an experiment in parts, then DONE.
pub fn send_done(
    sink: &mut dyn TelemetrySink,
    head: Head,
    stats: &AgentStats,
    scratch: &mut Vec<u8>,
) -> Result<(), TransportError> {
    done_messages(head, stats, scratch, |h, part| {
        sink.send(h, part.len(), &mut |out| out.copy_from_slice(part))
    })
}
