//! What one agent measures in one experiment: HdrHistograms of round time,
//! exchange latency, per-edge message latency and phase times (all in ns),
//! and byte counters. Recording never allocates.

use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};

/// Largest value a histogram holds: one hour in ns.
const MAX_NS: u64 = 3_600_000_000_000;

/// A histogram of nanoseconds, 1 ns to 1 h, 3 significant digits.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid bounds")
}

/// The phases of a round.
pub const PHASES: [&str; 5] = ["gradient", "encode", "wait", "decode", "step"];

/// One agent's figures for one experiment.
#[derive(Debug, Clone)]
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
}

/// Peak resident set size of this process, KiB: `VmHWM` of
/// `/proc/self/status`. (`getrusage`'s maximum survives `exec`, so in an
/// agent it would report the orchestrator it was forked from.) Read at the
/// end of an experiment, outside the round loop.
pub fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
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
    }

    /// Serializes for the telemetry channel.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(b"CPST");
        let put = |out: &mut Vec<u8>, v: u64| out.extend_from_slice(&v.to_le_bytes());
        put(out, self.neighbors.len() as u64);
        for (&j, &b) in self.neighbors.iter().zip(&self.bytes_received) {
            put(out, j as u64);
            put(out, b);
        }
        put(out, self.messages_published);
        put(out, self.bytes_published);
        put(out, self.rounds);
        put(out, self.wall_ns);
        put(out, self.peak_rss_kib);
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

    /// Parses [`AgentStats::encode`].
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        let mut r = Reader { b: bytes, pos: 0 };
        if r.take(4)? != b"CPST" {
            return Err("not an agent statistics record".into());
        }
        let deg = r.u64()? as usize;
        if deg > 1 << 16 {
            return Err(format!("implausible degree {deg}"));
        }
        let mut neighbors = Vec::with_capacity(deg);
        let mut bytes_received = Vec::with_capacity(deg);
        for _ in 0..deg {
            neighbors.push(r.u64()? as u32);
            bytes_received.push(r.u64()?);
        }
        let messages_published = r.u64()?;
        let bytes_published = r.u64()?;
        let rounds = r.u64()?;
        let wall_ns = r.u64()?;
        let peak_rss_kib = r.u64()?;
        let mut de = Deserializer::new();
        let mut next = || -> Result<Histogram<u64>, String> {
            let n = r.u64()? as usize;
            let mut slice = r.take(n)?;
            de.deserialize(&mut slice)
                .map_err(|e| format!("bad histogram: {e:?}"))
        };
        let round_time = next()?;
        let exchange = next()?;
        let phases = [next()?, next()?, next()?, next()?, next()?];
        let message = (0..deg).map(|_| next()).collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            round_time,
            exchange,
            message,
            phases,
            neighbors,
            messages_published,
            bytes_published,
            bytes_received,
            rounds,
            wall_ns,
            peak_rss_kib,
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("truncated statistics record")?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, String> {
        let s = self.take(8)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_round_trip() {
        let mut s = AgentStats::new(&[2, 5]);
        for v in [1_000u64, 2_000, 3_000_000] {
            s.round_time.record(v).unwrap();
            s.message[1].record(v / 2).unwrap();
            s.phases[2].record(v + 7).unwrap();
        }
        s.bytes_received = vec![10, 20];
        s.rounds = 3;
        let mut buf = Vec::new();
        s.encode(&mut buf);
        let d = AgentStats::decode(&buf).unwrap();
        assert_eq!(d.round_time, s.round_time);
        assert_eq!(d.message[1], s.message[1]);
        assert_eq!(d.phases[2], s.phases[2]);
        assert_eq!(d.neighbors, vec![2, 5]);
        assert_eq!(d.bytes_received, vec![10, 20]);
        assert!(AgentStats::decode(&buf[..buf.len() - 1]).is_err());
    }
}
