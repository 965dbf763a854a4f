//! Where an agent sends its telemetry. The messages and their formats are
//! shared's ([`shared::telemetry`]); this is the sending side.

use crate::transport::TransportError;
use shared::telemetry::{AgentStats, done_messages};
pub use shared::telemetry::{
    Head, PART_LEN, Status, kind, max_sample_len, write_iterate, write_missing,
};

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
