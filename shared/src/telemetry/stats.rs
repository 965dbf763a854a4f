//! What one agent measures in one experiment, and its record on the
//! telemetry channel: HdrHistograms of round time, exchange latency,
//! per-edge message latency and phase times (all in ns), byte counters,
//! and the count of clock anomalies. Recording never allocates.
//!
//! The record is input to the orchestrator: [`AgentStats::decode`] checks
//! its length against [`max_record_len`], each histogram's bounds against
//! [`histogram`]'s (so merging can never fail), and the neighbour list
//! against the graph's.

use super::TelemetryError;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};

/// Largest value a histogram holds: one hour in ns.
pub const MAX_NS: u64 = 3_600_000_000_000;

/// Significant digits of every histogram.
const SIGFIG: u8 = 3;

/// A histogram of nanoseconds, 1 ns to 1 h, 3 significant digits.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, SIGFIG).expect("valid bounds")
}

/// The phases of a round.
pub const PHASES: [&str; 5] = ["gradient", "encode", "wait", "decode", "step"];

/// Start of a record: the format's name and version.
const MAGIC: &[u8; 4] = b"CPS2";

/// Histograms besides one per neighbour: round time, exchange, phases.
const FIXED_HISTOGRAMS: usize = 2 + PHASES.len();

/// Counters after the neighbour list: messages and bytes published,
/// rounds, wall time, peak memory, clock anomalies.
const COUNTERS: usize = 6;

/// One agent's figures for one experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentStats {
    /// Whole rounds.
    pub round_time: Histogram<u64>,
    /// From publishing the own round-k message to holding the last
    /// neighbour's round-k message.
    pub exchange: Histogram<u64>,
    /// Per neighbour slot: receive time minus the sender's timestamp.
    pub message: Vec<Histogram<u64>>,
    /// Phase times, in [`PHASES`] order.
    pub phases: [Histogram<u64>; 5],
    /// Neighbours, by slot.
    pub neighbors: Vec<u32>,
    /// Messages this agent published.
    pub messages_published: u64,
    /// Bytes it published (header + payload).
    pub bytes_published: u64,
    /// Per slot: bytes delivered from that neighbour (header + payload).
    pub bytes_received: Vec<u64>,
    /// Rounds completed.
    pub rounds: u64,
    /// Wall time of the experiment, ns.
    pub wall_ns: u64,
    /// Peak resident memory of the agent process so far, KiB.
    pub peak_rss_kib: u64,
    /// Messages received before the sender's timestamp: a clock that is
    /// not shared (or not monotonic). Counted, not recorded as latency.
    pub clock_anomalies: u64,
}

/// Longest record an agent of degree `deg` can send: every histogram at
/// its largest V2 encoding (a 40-byte header and a 9-byte varint per
/// count) plus the fixed fields.
pub fn max_record_len(deg: usize) -> usize {
    static COUNTS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let counts = *COUNTS.get_or_init(|| histogram().distinct_values());
    let per_histogram = 8 + 40 + 9 * counts;
    MAGIC.len() + 8 + 16 * deg + 8 * COUNTERS + (FIXED_HISTOGRAMS + deg) * per_histogram
}

impl AgentStats {
    /// Empty figures for an agent with these neighbours.
    pub fn new(neighbors: &[usize]) -> Self {
        Self {
            round_time: histogram(),
            exchange: histogram(),
            message: neighbors.iter().map(|_| histogram()).collect(),
            phases: std::array::from_fn(|_| histogram()),
            neighbors: neighbors.iter().map(|&j| j as u32).collect(),
            messages_published: 0,
            bytes_published: 0,
            bytes_received: vec![0; neighbors.len()],
            rounds: 0,
            wall_ns: 0,
            peak_rss_kib: 0,
            clock_anomalies: 0,
        }
    }

    /// Clears every figure for the next experiment (keeps the memory).
    pub fn reset(&mut self) {
        self.round_time.reset();
        self.exchange.reset();
        self.message.iter_mut().for_each(Histogram::reset);
        self.phases.iter_mut().for_each(Histogram::reset);
        self.messages_published = 0;
        self.bytes_published = 0;
        self.bytes_received.fill(0);
        self.rounds = 0;
        self.wall_ns = 0;
        self.clock_anomalies = 0;
    }

    /// Records the latency of a message from neighbour `slot`, sent at
    /// `sent_ns` and received at `recv_ns` on the same clock; a receive
    /// time before the send time is a clock anomaly, counted.
    #[inline]
    pub fn record_message(&mut self, slot: usize, sent_ns: u64, recv_ns: u64) {
        match recv_ns.checked_sub(sent_ns) {
            Some(latency) => self.message[slot].saturating_record(latency.max(1)),
            None => self.clock_anomalies += 1,
        }
    }

    /// Serializes for the telemetry channel.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(MAGIC);
        let put = |out: &mut Vec<u8>, v: u64| out.extend_from_slice(&v.to_le_bytes());
        put(out, self.neighbors.len() as u64);
        for (&j, &b) in self.neighbors.iter().zip(&self.bytes_received) {
            put(out, j as u64);
            put(out, b);
        }
        for v in [
            self.messages_published,
            self.bytes_published,
            self.rounds,
            self.wall_ns,
            self.peak_rss_kib,
            self.clock_anomalies,
        ] {
            put(out, v);
        }
        let mut ser = V2Serializer::new();
        let hists = [&self.round_time, &self.exchange]
            .into_iter()
            .chain(self.phases.iter())
            .chain(self.message.iter());
        for h in hists {
            let mut buf = Vec::new();
            ser.serialize(h, &mut buf)
                .expect("serializing into memory cannot fail");
            put(out, buf.len() as u64);
            out.extend_from_slice(&buf);
        }
    }

    /// Parses [`AgentStats::encode`] of an agent whose neighbours are
    /// `neighbors`. Every histogram has [`histogram`]'s bounds.
    pub fn decode(bytes: &[u8], neighbors: &[usize]) -> Result<Self, TelemetryError> {
        let bad = |why: String| TelemetryError::Record(why);
        let mut r = Reader { b: bytes, pos: 0 };
        if r.take(4)? != MAGIC {
            return Err(bad("not an agent statistics record".into()));
        }
        let deg = r.u64()?;
        if deg != neighbors.len() as u64 {
            return Err(bad(format!(
                "{deg} neighbours, the graph gives it {}",
                neighbors.len()
            )));
        }
        let mut ids = Vec::with_capacity(neighbors.len());
        let mut bytes_received = Vec::with_capacity(neighbors.len());
        for &want in neighbors {
            let j = r.u64()?;
            if j != want as u64 {
                return Err(bad(format!(
                    "neighbour {j} where the graph has agent {want}"
                )));
            }
            ids.push(want as u32);
            bytes_received.push(r.u64()?);
        }
        let [
            messages_published,
            bytes_published,
            rounds,
            wall_ns,
            peak_rss_kib,
            clock_anomalies,
        ] = [r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?];
        let mut de = Deserializer::new();
        let mut next = || -> Result<Histogram<u64>, TelemetryError> {
            let n = r.u64()?;
            let slice = r.take(usize::try_from(n).unwrap_or(usize::MAX))?;
            check_v2_header(slice)?;
            let h: Histogram<u64> = de
                .deserialize(&mut &slice[..])
                .map_err(|e| bad(format!("bad histogram: {e:?}")))?;
            if (h.low(), h.high(), h.sigfig()) != (1, MAX_NS, SIGFIG) {
                return Err(bad("a histogram with other bounds".into()));
            }
            Ok(h)
        };
        let round_time = next()?;
        let exchange = next()?;
        let phases = [next()?, next()?, next()?, next()?, next()?];
        let message = (0..neighbors.len())
            .map(|_| next())
            .collect::<Result<Vec<_>, _>>()?;
        if r.pos != bytes.len() {
            return Err(bad(format!(
                "{} bytes after the record",
                bytes.len() - r.pos
            )));
        }
        Ok(Self {
            round_time,
            exchange,
            message,
            phases,
            neighbors: ids,
            messages_published,
            bytes_published,
            bytes_received,
            rounds,
            wall_ns,
            peak_rss_kib,
            clock_anomalies,
        })
    }
}

/// Checks a V2 histogram header before the deserializer sizes a histogram
/// from it: only [`histogram`]'s bounds are accepted, so nothing larger is
/// ever allocated. The header is big endian: cookie, payload length,
/// normalizing offset, significant digits (u32 each), then the lowest
/// discernible and highest trackable values (u64 each).
fn check_v2_header(b: &[u8]) -> Result<(), TelemetryError> {
    let u32_at = |i: usize| {
        b.get(i..i + 4)
            .map(|s| u32::from_be_bytes(s.try_into().unwrap()))
    };
    let u64_at = |i: usize| {
        b.get(i..i + 8)
            .map(|s| u64::from_be_bytes(s.try_into().unwrap()))
    };
    let ok =
        u32_at(12) == Some(SIGFIG as u32) && u64_at(16) == Some(1) && u64_at(24) == Some(MAX_NS);
    if !ok {
        return Err(TelemetryError::Record(
            "a histogram header with other bounds".into(),
        ));
    }
    // the deserializer zero-fills a buffer of the declared payload length
    // before it reads: a declared 4 GiB would be allocated and touched
    let declared = u32_at(4).map(|n| n as usize);
    if declared != Some(b.len().saturating_sub(V2_HEADER_LEN)) {
        return Err(TelemetryError::Record(format!(
            "a histogram whose header declares a payload of {} bytes in {} bytes",
            declared.unwrap_or(0),
            b.len().saturating_sub(V2_HEADER_LEN)
        )));
    }
    // a record shorter than the header is the deserializer's to reject
    check_v2_counts(b.get(V2_HEADER_LEN..).unwrap_or_default())
}

/// Checks a V2 payload's counts before the deserializer reads them. They
/// are zigzag-coded LEB128 varints of at most 9 bytes, the 9th taken whole;
/// a negative one is a run of zeros. The deserializer negates that run
/// without a check, so the one code that decodes to `i64::MIN` (`u64::MAX`)
/// would overflow, a panic wherever overflow checks are on.
fn check_v2_counts(payload: &[u8]) -> Result<(), TelemetryError> {
    let mut i = 0;
    while i < payload.len() {
        let mut value = 0u64;
        let mut k = 0;
        loop {
            // a varint cut short is the deserializer's error to report
            let Some(&byte) = payload.get(i + k) else {
                return Ok(());
            };
            if k == 8 {
                value |= u64::from(byte) << 56;
                k += 1;
                break;
            }
            value |= u64::from(byte & 0x7f) << (7 * k);
            k += 1;
            if byte & 0x80 == 0 {
                break;
            }
        }
        if value == u64::MAX {
            return Err(TelemetryError::Record(
                "a histogram whose counts hold a run of zeros out of range".into(),
            ));
        }
        i += k;
    }
    Ok(())
}

/// Bytes of a V2 histogram header: cookie, payload length, normalizing
/// offset, significant digits, lowest and highest values, and the
/// integer-to-double ratio.
const V2_HEADER_LEN: usize = 40;

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], TelemetryError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| TelemetryError::Record("truncated statistics record".into()))?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, TelemetryError> {
        let s = self.take(8)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample() -> AgentStats {
        let mut s = AgentStats::new(&[2, 5]);
        for v in [1_000u64, 2_000, 3_000_000] {
            s.round_time.record(v).unwrap();
            s.message[1].record(v / 2).unwrap();
            s.phases[2].record(v + 7).unwrap();
        }
        s.bytes_received = vec![10, 20];
        s.rounds = 3;
        s.record_message(0, 10, 5);
        s
    }

    #[test]
    fn stats_round_trip() {
        let s = sample();
        assert_eq!(s.clock_anomalies, 1, "a receive before the send is counted");
        assert_eq!(s.message[0].len(), 0, "and not recorded as a latency");
        let mut buf = Vec::new();
        s.encode(&mut buf);
        assert!(buf.len() <= max_record_len(2));
        let d = AgentStats::decode(&buf, &[2, 5]).unwrap();
        assert_eq!(d, s);
        assert!(AgentStats::decode(&buf[..buf.len() - 1], &[2, 5]).is_err());
        assert!(
            AgentStats::decode(&buf, &[2, 4]).is_err(),
            "another neighbour"
        );
        assert!(AgentStats::decode(&buf, &[2]).is_err(), "another degree");
        let mut long = buf.clone();
        long.push(0);
        assert!(AgentStats::decode(&long, &[2, 5]).is_err());
    }

    #[test]
    fn a_histogram_declaring_more_payload_than_it_holds_is_rejected_before_it_is_built() {
        let mut buf = Vec::new();
        sample().encode(&mut buf);
        // the first histogram's V2 cookie, then its big-endian payload length
        let at = buf
            .windows(3)
            .position(|w| w == [0x1c, 0x84, 0x93])
            .expect("a V2 cookie")
            + 4;
        for declared in [u32::MAX, 0] {
            let mut bad = buf.clone();
            bad[at..at + 4].copy_from_slice(&declared.to_be_bytes());
            let e = AgentStats::decode(&bad, &[2, 5]).unwrap_err();
            assert!(
                e.to_string()
                    .contains(&format!("declares a payload of {declared} bytes")),
                "{e}"
            );
        }
    }

    #[test]
    fn a_zero_run_that_would_overflow_the_deserializer_is_rejected() {
        let mut buf = Vec::new();
        sample().encode(&mut buf);
        let at = buf
            .windows(3)
            .position(|w| w == [0x1c, 0x84, 0x93])
            .expect("a V2 cookie");
        let payload_len = u32::from_be_bytes(buf[at + 4..at + 8].try_into().unwrap()) as usize;
        let start = at + V2_HEADER_LEN;
        assert!(check_v2_counts(&buf[start..start + payload_len]).is_ok());
        // the payload's first count becomes the 9-byte code of u64::MAX
        // (zigzag i64::MIN), and the declared length follows
        let mut bad = buf[..start].to_vec();
        bad.extend_from_slice(&[0xff; 9]);
        bad.extend_from_slice(&buf[start + 1..]);
        // the V2 header's payload length and the record's own length of
        // the histogram (u64, little endian, before the cookie) grow by 8
        let grown = (payload_len + 8) as u32;
        bad[at + 4..at + 8].copy_from_slice(&grown.to_be_bytes());
        let framed = u64::from_le_bytes(bad[at - 8..at].try_into().unwrap()) + 8;
        bad[at - 8..at].copy_from_slice(&framed.to_le_bytes());
        let e = AgentStats::decode(&bad, &[2, 5]).unwrap_err();
        assert!(e.to_string().contains("run of zeros out of range"), "{e}");
        // the largest code below it is a valid zero run, not this error
        let mut near = [0xff; 9];
        near[0] = 0xfd;
        assert!(check_v2_counts(&near).is_ok());
        assert!(check_v2_counts(&[0xff; 9]).is_err());
        assert!(
            check_v2_counts(&[0x80, 0x80]).is_ok(),
            "cut short: not ours"
        );
    }

    #[test]
    fn a_histogram_shorter_than_its_header_is_an_error_not_a_panic() {
        let mut buf = Vec::new();
        sample().encode(&mut buf);
        let at = buf
            .windows(3)
            .position(|w| w == [0x1c, 0x84, 0x93])
            .expect("a V2 cookie");
        // the first histogram cut to 32 bytes of its header, declaring no payload
        let mut short = buf[..at + 32].to_vec();
        short[at + 4..at + 8].copy_from_slice(&0u32.to_be_bytes());
        short[at - 8..at].copy_from_slice(&32u64.to_le_bytes());
        assert!(AgentStats::decode(&short, &[2, 5]).is_err());
    }

    #[test]
    fn a_histogram_with_other_bounds_is_rejected_before_it_is_built() {
        let mut s = sample();
        s.message[1] = Histogram::new_with_bounds(1, u64::MAX / 4, 5).unwrap();
        let mut buf = Vec::new();
        s.encode(&mut buf);
        let e = AgentStats::decode(&buf, &[2, 5]).unwrap_err();
        assert!(e.to_string().contains("other bounds"), "{e}");
    }
}
