//! Exchange-only rounds for transport benchmarks (`cpsgd bench`): the same
//! transport, header and round protocol as the round loop, with no
//! gradient and no codec, gathered by the round loop's own [`gather`]. The
//! sender writes every payload byte (as an encoder would); receivers check
//! the header and sample the payload.

use crate::clock::now_ns;
use crate::control::Control;
use crate::error::{NodeError, stopped};
use crate::gather::{Gathered, Round, gather, round_timeout};
use crate::runtime::head;
use crate::stats::AgentStats;
use crate::telemetry::{self, Head, Status, TelemetrySink, kind};
use crate::transport::Transport;
use shared::compress::{CodecId, WireFloat};
use shared::config::Plan;
use shared::links::Incoming;
use shared::wire::{Expected, HEADER_LEN, MessageHeader, ProtocolError};
use std::time::Duration;

/// The byte round `t` writes.
fn pattern(t: u64, sender: usize) -> u8 {
    (t as u8).wrapping_mul(31).wrapping_add(sender as u8)
}

/// Runs `plan.rounds()` exchanges of `payload` bytes as agent `id`.
pub fn run<T: Transport>(
    plan: &Plan,
    id: usize,
    payload: usize,
    control: &Control,
    transport: &mut T,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let startup = Duration::from_millis(plan.config.runtime.startup_timeout_ms);
    let stop = control.stop();
    transport.connect(startup)?;
    sink.connect(startup)?;
    sink.send(head(id, kind::READY, 0), 0, &mut |_| {})?;
    control.wait_for_go(startup)?;
    let nb = plan.graph.neighbors(id).to_vec();
    let clock = control.clock_deltas(&nb);
    let mut stats = AgentStats::new(&nb);
    let mut got = vec![false; nb.len()];
    let mut want = Vec::with_capacity(nb.len());
    let msg_bytes = (HEADER_LEN + payload) as u64;
    let mut slowest = Duration::ZERO;
    let mut incoming = plan
        .network
        .as_ref()
        .map(|net| Incoming::new(net, id, &nb, |j| plan.graph.neighbors(j), 0));
    let start_ns = now_ns();
    for t in 0..plan.rounds() {
        if stop.requested() {
            return Err(stopped(stop));
        }
        let t0 = now_ns();
        send_pattern(transport, id, t, payload)?;
        let t1 = now_ns();
        let round = Round {
            agent: id,
            neighbors: &nb,
            experiment: 0,
            round: t,
            aborted: &[],
            timeout: round_timeout(plan, slowest, msg_bytes),
            changing: false,
            clock: &clock,
            stop,
        };
        expect_from_all(&mut want, &nb, t, payload);
        let check = pattern_check(t, &nb, payload);
        let links = incoming.as_mut();
        let gathered = gather(transport, &round, links, &want, &mut got, &mut stats, check)?;
        let last = completed(gathered, t)?;
        let t2 = now_ns();
        record(&mut stats, t, [t0, t1, last, t2], msg_bytes);
        slowest = slowest.max(Duration::from_nanos(t2 - t0));
    }
    stats.wall_ns = now_ns() - start_ns;
    stats.peak_rss_kib = crate::stats::peak_rss_kib();
    transport.finish(startup)?;
    let mut scratch = Vec::new();
    let done = Head {
        status: Status::Ok as u32,
        round: stats.rounds,
        ..head(id, kind::DONE, 0)
    };
    telemetry::send_done(sink, done, &stats, &mut scratch)?;
    sink.send(head(id, kind::FINISHED, 0), 0, &mut |_| {})?;
    Ok(())
}

/// Sends round `t`'s message to every neighbour: `payload` bytes of the
/// round's pattern, every byte written.
fn send_pattern<T: Transport>(
    transport: &mut T,
    id: usize,
    t: u64,
    payload: usize,
) -> Result<(), NodeError> {
    let h = MessageHeader::new(
        id as u32,
        0,
        t,
        CodecId::Identity,
        WireFloat::F32,
        payload,
        0,
    );
    let b = pattern(t, id);
    transport
        .send(h, payload, |buf| {
            buf.fill(b);
            Ok::<(), ()>(())
        })?
        .expect("filling cannot fail");
    Ok(())
}

/// Round `t`'s message from every neighbour, as `gather` expects them.
fn expect_from_all(want: &mut Vec<Option<Expected>>, nb: &[usize], t: u64, payload: usize) {
    want.clear();
    want.extend(nb.iter().map(|&j| {
        Some(Expected {
            sender: j as u32,
            experiment: 0,
            round: t,
            codec: CodecId::Identity,
            payload_len: payload,
            wire: WireFloat::F32,
            recipient: None,
            skips: false,
            sections: 1,
        })
    }));
}

/// Checks a received payload against its sender's pattern of round `t`
/// (a sample of its bytes, and the last).
fn pattern_check(
    t: u64,
    nb: &[usize],
    payload: usize,
) -> impl Fn(usize, &[u8]) -> Result<(), ProtocolError> + '_ {
    move |slot, p| {
        let b = pattern(t, nb[slot]);
        let ok = p.iter().step_by(4096).all(|&x| x == b) && p.last().is_none_or(|&x| x == b);
        if ok {
            Ok(())
        } else {
            Err(ProtocolError::PayloadLen {
                expected: payload,
                got: p.len(),
            })
        }
    }
}

/// When the round's last message was taken; the bench sends no abort
/// notice, so one is a broken protocol.
fn completed(g: Gathered, t: u64) -> Result<u64, NodeError> {
    match g {
        Gathered::Complete { last_ns, .. } => Ok(last_ns),
        Gathered::Aborted { sender } => Err(NodeError::Protocol {
            sender,
            experiment: 0,
            round: t,
            source: ProtocolError::UnexpectedAbort,
        }),
    }
}

/// Records round `t`, from its start, its send's end, its last message
/// and its end (ns).
fn record(stats: &mut AgentStats, t: u64, [t0, t1, last, t2]: [u64; 4], msg_bytes: u64) {
    let rec = |h: &mut hdrhistogram::Histogram<u64>, v: u64| h.saturating_record(v.max(1));
    rec(&mut stats.round_time, t2 - t0);
    rec(&mut stats.exchange, last.saturating_sub(t1));
    rec(&mut stats.phases[1], t1 - t0);
    rec(&mut stats.phases[2], t2 - t1);
    stats.messages_published += 1;
    stats.bytes_published += msg_bytes;
    stats.rounds = t + 1;
}
