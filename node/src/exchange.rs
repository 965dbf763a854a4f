//! Exchange-only rounds for transport benchmarks (`cpsgd bench`): the same
//! transport, header and round protocol as the round loop, with no
//! gradient and no codec, gathered by the round loop's own [`gather`]. The
//! sender writes every payload byte (as an encoder would); receivers check
//! the header and sample the payload.

use crate::clock::now_ns;
use crate::control::Control;
use crate::error::{NodeError, stopped};
use crate::gather::{Gathered, Round, gather, round_timeout};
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
    let head = |kind| Head {
        kind,
        agent: id as u32,
        ..Head::default()
    };
    sink.send(head(kind::READY), 0, &mut |_| {})?;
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
        let check = |slot: usize, p: &[u8]| {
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
        };
        let links = incoming.as_mut();
        let last = match gather(transport, &round, links, &want, &mut got, &mut stats, check)? {
            Gathered::Complete { last_ns, .. } => last_ns,
            // the bench sends no abort notice: one is a broken protocol
            Gathered::Aborted { sender } => {
                return Err(NodeError::Protocol {
                    sender,
                    experiment: 0,
                    round: t,
                    source: ProtocolError::UnexpectedAbort,
                });
            }
        };
        let t2 = now_ns();
        let rec = |h: &mut hdrhistogram::Histogram<u64>, v: u64| h.saturating_record(v.max(1));
        rec(&mut stats.round_time, t2 - t0);
        rec(&mut stats.exchange, last.saturating_sub(t1));
        rec(&mut stats.phases[1], t1 - t0);
        rec(&mut stats.phases[2], t2 - t1);
        stats.messages_published += 1;
        stats.bytes_published += msg_bytes;
        stats.rounds = t + 1;
        slowest = slowest.max(Duration::from_nanos(t2 - t0));
    }
    stats.wall_ns = now_ns() - start_ns;
    stats.peak_rss_kib = crate::stats::peak_rss_kib();
    transport.finish(startup)?;
    let mut scratch = Vec::new();
    let done = Head {
        status: Status::Ok as u32,
        round: stats.rounds,
        ..head(kind::DONE)
    };
    telemetry::send_done(sink, done, &stats, &mut scratch)?;
    sink.send(head(kind::FINISHED), 0, &mut |_| {})?;
    Ok(())
}
