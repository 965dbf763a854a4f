//! Agent → orchestrator telemetry: what the orchestrator needs to write the
//! same `trace.csv` as the in-process engine (iterates at logged rounds and
//! cumulative traffic), plus each agent's measurements per experiment.

use crate::stats::AgentStats;
use crate::transport::TransportError;

/// Message kinds.
pub mod kind {
    /// Connected and about to start.
    pub const READY: u32 = 1;
    /// `x_i` at a logged round; payload: `d` f64, little endian.
    pub const ITERATE: u32 = 2;
    /// An experiment ended; payload: [`super::AgentStats::encode`].
    pub const DONE: u32 = 3;
    /// Every experiment ended; the agent waits to be released.
    pub const FINISHED: u32 = 4;
    /// The agent stops with an error; payload: UTF-8 text.
    pub const FAILED: u32 = 5;
    /// A divergence notice; payload: UTF-8 text.
    pub const DIVERGED: u32 = 6;
    /// A part of an experiment's statistics record: `round` is the offset
    /// of this part, `bits` the record's total length; DONE follows the
    /// last part.
    pub const STATS_PART: u32 = 7;
}

/// How an experiment ended for one agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Status {
    /// Every round ran.
    Ok = 0,
    /// This agent's iterate diverged.
    Diverged = 1,
    /// A neighbour's abort notice stopped it.
    Aborted = 2,
}

impl Status {
    /// From the wire.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Ok,
            1 => Self::Diverged,
            2 => Self::Aborted,
            _ => return None,
        })
    }
}

/// The fixed part of a telemetry message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Head {
    /// One of [`kind`].
    pub kind: u32,
    /// Sending agent.
    pub agent: u32,
    /// Experiment index.
    pub experiment: u32,
    /// [`Status`] for DONE.
    pub status: u32,
    /// Round (ITERATE: of the iterate; DONE/FAILED: last round reached).
    pub round: u64,
    /// Cumulative nominal bits the agent sent in this experiment.
    pub bits: u64,
    /// Cumulative wire bytes it sent.
    pub wire_bytes: u64,
}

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

/// Writes `x` as little-endian f64 into `out`.
pub fn write_iterate(x: &[f64], out: &mut [u8]) {
    for (v, o) in x.iter().zip(out.chunks_exact_mut(8)) {
        o.copy_from_slice(&v.to_le_bytes());
    }
}

/// Reads an ITERATE payload into `x`.
pub fn read_iterate(payload: &[u8], x: &mut [f64]) -> Result<(), String> {
    if payload.len() != x.len() * 8 {
        return Err(format!(
            "iterate of {} bytes, expected {}",
            payload.len(),
            x.len() * 8
        ));
    }
    for (b, v) in payload.chunks_exact(8).zip(x.iter_mut()) {
        *v = f64::from_le_bytes(b.try_into().expect("8 bytes"));
    }
    Ok(())
}

/// Largest payload of one telemetry sample besides iterates; statistics
/// records travel in parts of at most this size.
pub const PART_LEN: usize = 16 * 1024;

/// Telemetry samples must hold an iterate or a part.
pub fn max_sample_len(dim: usize) -> usize {
    (dim * 8).max(PART_LEN)
}

/// Sends the statistics of an experiment in parts, then DONE.
pub fn send_done(
    sink: &mut dyn TelemetrySink,
    head: Head,
    stats: &AgentStats,
    scratch: &mut Vec<u8>,
) -> Result<(), TransportError> {
    stats.encode(scratch);
    let total = scratch.len();
    for (k, part) in scratch.chunks(PART_LEN).enumerate() {
        let h = Head {
            kind: kind::STATS_PART,
            round: (k * PART_LEN) as u64,
            bits: total as u64,
            wire_bytes: 0,
            ..head
        };
        sink.send(h, part.len(), &mut |out| out.copy_from_slice(part))?;
    }
    sink.send(head, 0, &mut |_| {})
}
