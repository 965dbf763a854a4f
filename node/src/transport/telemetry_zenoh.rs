//! Telemetry over zenoh, for agents on other hosts: each agent puts on
//! `cpsgd/<prefix>/t/a<i>` (reliable, `CongestionControl::Block`: nothing
//! is dropped, a slow orchestrator slows the agent), the orchestrator
//! subscribes to `cpsgd/<prefix>/t/*`. A message is the [`Head`] (64
//! bytes, little endian) then the payload.

use super::TransportError;
use super::zenoh_session::{self, Session};
use crate::telemetry::{Collector, Head, TelemetrySink};
use ::zenoh::Wait as _;
use ::zenoh::bytes::ZBytes;
use ::zenoh::qos::CongestionControl;
use ::zenoh::sample::Sample;
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Bytes of an encoded [`Head`].
pub const HEAD_LEN: usize = 64;

/// The key agent `i` sends its telemetry on.
pub fn telemetry_key(prefix: &str, i: usize) -> String {
    zenoh_session::key(prefix, &format!("t/a{i}"))
}

/// The liveliness token of the orchestrator of a run.
pub fn orchestrator_key(prefix: &str) -> String {
    zenoh_session::key(prefix, "alive/orchestrator")
}

/// Writes `h` as [`HEAD_LEN`] little-endian bytes.
pub fn encode_head(h: &Head, out: &mut [u8]) {
    let words32 = [h.kind, h.agent, h.experiment, h.status];
    for (i, w) in words32.iter().enumerate() {
        out[i * 4..i * 4 + 4].copy_from_slice(&w.to_le_bytes());
    }
    let words64 = [
        h.round,
        h.bits,
        h.wire_bytes,
        h.time_ns,
        h.skipped,
        h.degree,
    ];
    for (i, w) in words64.iter().enumerate() {
        out[16 + i * 8..24 + i * 8].copy_from_slice(&w.to_le_bytes());
    }
}

/// Reads a head written by [`encode_head`]; `None` when too short.
pub fn decode_head(b: &[u8]) -> Option<Head> {
    if b.len() < HEAD_LEN {
        return None;
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    Some(Head {
        kind: u32_at(0),
        agent: u32_at(4),
        experiment: u32_at(8),
        status: u32_at(12),
        round: u64_at(16),
        bits: u64_at(24),
        wire_bytes: u64_at(32),
        time_ns: u64_at(40),
        skipped: u64_at(48),
        degree: u64_at(56),
    })
}

/// An agent's telemetry publisher over zenoh.
pub struct ZenohTelemetry {
    publisher: ::zenoh::pubsub::Publisher<'static>,
    orchestrator: ::zenoh::pubsub::Subscriber<::zenoh::handlers::FifoChannelHandler<Sample>>,
    seen: bool,
}

impl std::fmt::Debug for ZenohTelemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ZenohTelemetry")
    }
}

impl ZenohTelemetry {
    /// Agent `id`'s telemetry on `session` (connected to the orchestrator).
    pub fn open(session: &Session, prefix: &str, id: usize) -> Result<Self, TransportError> {
        let publisher = session
            .declare_publisher(telemetry_key(prefix, id))
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| TransportError(format!("cannot declare the telemetry publisher: {e}")))?;
        let orchestrator = session
            .liveliness()
            .declare_subscriber(orchestrator_key(prefix))
            .history(true)
            .with(::zenoh::handlers::FifoChannel::new(16))
            .wait()
            .map_err(|e| TransportError(format!("cannot watch the orchestrator: {e}")))?;
        Ok(Self {
            publisher,
            orchestrator,
            seen: false,
        })
    }
}

impl TelemetrySink for ZenohTelemetry {
    fn send(
        &mut self,
        head: Head,
        len: usize,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<(), TransportError> {
        let mut msg = vec![0u8; HEAD_LEN + len];
        encode_head(&head, &mut msg[..HEAD_LEN]);
        fill(&mut msg[HEAD_LEN..]);
        self.publisher
            .put(msg)
            .wait()
            .map_err(|e| TransportError(format!("cannot send telemetry over zenoh: {e}")))
    }

    fn connect(&mut self, timeout: Duration) -> Result<(), TransportError> {
        // the orchestrator declares its token after its subscription, so
        // once the token is seen nothing sent is lost
        let start = Instant::now();
        while !self.seen {
            match self.orchestrator.recv_timeout(Duration::from_millis(50)) {
                Ok(Some(s)) if s.kind() == ::zenoh::sample::SampleKind::Put => self.seen = true,
                Ok(_) => {}
                Err(e) => return Err(TransportError(format!("orchestrator watch: {e}"))),
            }
            if !self.seen && (start.elapsed() > timeout || crate::signals::requested()) {
                return Err(TransportError(
                    "the orchestrator's zenoh session never appeared".into(),
                ));
            }
        }
        Ok(())
    }
}

/// Messages queued before the subscription callback waits for the
/// orchestrator to drain (back-pressure through zenoh to the agents).
const QUEUE_CAP: usize = 4096;

#[derive(Debug, Default)]
struct Queue {
    items: VecDeque<ZBytes>,
    closed: bool,
}

#[derive(Debug, Default)]
struct Shared {
    queue: Mutex<Queue>,
    room: Condvar,
}

/// The orchestrator's zenoh end of the telemetry.
pub struct ZenohCollector {
    shared: Arc<Shared>,
    _subscriber: ::zenoh::pubsub::Subscriber<()>,
    _token: ::zenoh::liveliness::LivelinessToken,
}

impl std::fmt::Debug for ZenohCollector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ZenohCollector")
    }
}

impl ZenohCollector {
    /// Subscribes to every agent's telemetry of run `prefix` on `session`,
    /// then declares the orchestrator's liveliness token.
    pub fn create(session: &Session, prefix: &str) -> Result<Self, TransportError> {
        let shared = Arc::new(Shared::default());
        let s2 = shared.clone();
        let subscriber = session
            .declare_subscriber(zenoh_session::key(prefix, "t/*"))
            .callback(move |s: Sample| {
                let mut q = s2.queue.lock().unwrap_or_else(|p| p.into_inner());
                while q.items.len() >= QUEUE_CAP && !q.closed {
                    q = s2
                        .room
                        .wait_timeout(q, Duration::from_millis(100))
                        .unwrap_or_else(|p| p.into_inner())
                        .0;
                }
                q.items.push_back(s.payload().clone());
            })
            .wait()
            .map_err(|e| TransportError(format!("cannot subscribe to telemetry: {e}")))?;
        let token = session
            .liveliness()
            .declare_token(orchestrator_key(prefix))
            .wait()
            .map_err(|e| TransportError(format!("cannot declare the orchestrator token: {e}")))?;
        Ok(Self {
            shared,
            _subscriber: subscriber,
            _token: token,
        })
    }
}

impl Drop for ZenohCollector {
    fn drop(&mut self) {
        let mut q = self.shared.queue.lock().unwrap_or_else(|p| p.into_inner());
        q.closed = true;
        self.shared.room.notify_all();
    }
}

impl Collector for ZenohCollector {
    fn drain(
        &mut self,
        until: Instant,
        f: &mut dyn FnMut(Head, &[u8]),
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        loop {
            let next = {
                let mut q = self.shared.queue.lock().unwrap_or_else(|p| p.into_inner());
                let m = q.items.pop_front();
                self.shared.room.notify_one();
                m
            };
            let Some(m) = next else { break };
            let bytes = m.to_bytes();
            let head = decode_head(&bytes).ok_or_else(|| {
                TransportError(format!(
                    "a telemetry message of {} bytes, shorter than its head",
                    bytes.len()
                ))
            })?;
            f(head, &bytes[HEAD_LEN..]);
            n += 1;
            if Instant::now() >= until {
                break;
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heads_round_trip() {
        let h = Head {
            kind: 3,
            agent: 7,
            experiment: 2,
            status: 1,
            round: u64::MAX - 1,
            bits: 12345,
            wire_bytes: 1 << 40,
            time_ns: u64::MAX - 7,
            skipped: 99,
            degree: 5,
        };
        let mut b = [0u8; HEAD_LEN];
        encode_head(&h, &mut b);
        assert_eq!(decode_head(&b), Some(h));
        assert_eq!(decode_head(&b[..HEAD_LEN - 1]), None);
    }
}
