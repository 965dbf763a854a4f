//! Exchange-only rounds for transport benchmarks (`cpsgd bench`): the same
//! transport, header and round protocol as the round loop, with no
//! gradient and no codec. The sender writes every payload byte (as an
//! encoder would); receivers check the header and sample the payload.

use crate::clock::now_ns;
use crate::runtime::NodeError;
use crate::signals;
use crate::stats::AgentStats;
use crate::telemetry::{self, Head, Status, TelemetrySink, kind};
use crate::transport::Transport;
use shared::compress::{CodecId, WireFloat};
use shared::config::Plan;
use shared::wire::{Expected, HEADER_LEN, MessageHeader, ProtocolError};
use std::time::{Duration, Instant};

/// The byte round `t` writes.
fn pattern(t: u64, sender: usize) -> u8 {
    (t as u8).wrapping_mul(31).wrapping_add(sender as u8)
}

/// Runs `plan.rounds()` exchanges of `payload` bytes as agent `id`.
pub fn run<T: Transport>(
    plan: &Plan,
    id: usize,
    payload: usize,
    transport: &mut T,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let startup = Duration::from_millis(plan.config.runtime.startup_timeout_ms);
    transport.connect(startup)?;
    sink.connect(startup)?;
    let head = |kind| Head {
        kind,
        agent: id as u32,
        ..Head::default()
    };
    sink.send(head(kind::READY), 0, &mut |_| {})?;
    crate::control::wait_for_go(startup).map_err(NodeError::Stopped)?;
    let nb = plan.graph.neighbors(id).to_vec();
    let mut stats = AgentStats::new(&nb);
    let mut got = vec![false; nb.len()];
    let msg_bytes = (HEADER_LEN + payload) as u64;
    let timeout = Duration::from_millis(plan.config.runtime.round_timeout_ms.unwrap_or(10_000));
    let start_ns = now_ns();
    for t in 0..plan.rounds() {
        if signals::requested() {
            return Err(NodeError::Stopped("a stop request".into()));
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
        got.fill(false);
        let mut have = 0;
        let mut last = t1;
        let started = Instant::now();
        while have < nb.len() {
            for slot in 0..nb.len() {
                if got[slot] {
                    continue;
                }
                let sender = nb[slot];
                let want = Expected {
                    sender: sender as u32,
                    experiment: 0,
                    round: t,
                    codec: CodecId::Identity,
                    payload_len: payload,
                    wire: WireFloat::F32,
                };
                let seen = transport.receive(slot, |h, p| {
                    let recv = now_ns();
                    h.check(&want, p.len())?;
                    let b = pattern(t, sender);
                    let ok =
                        p.iter().step_by(4096).all(|&x| x == b) && p.last().is_none_or(|&x| x == b);
                    if !ok {
                        return Err(ProtocolError::PayloadLen {
                            expected: payload,
                            got: p.len(),
                        });
                    }
                    Ok((recv, h.send_time_ns))
                })?;
                if let Some(r) = seen {
                    let (recv, sent) = r.map_err(|source| NodeError::Protocol {
                        sender,
                        experiment: 0,
                        round: t,
                        source,
                    })?;
                    stats.record_message(slot, sent, recv);
                    stats.bytes_received[slot] += msg_bytes;
                    got[slot] = true;
                    have += 1;
                    last = recv;
                }
            }
            if have < nb.len() {
                if started.elapsed() > timeout {
                    return Err(NodeError::Timeout {
                        missing: (0..nb.len()).filter(|&s| !got[s]).map(|s| nb[s]).collect(),
                        experiment: 0,
                        round: t,
                        waited: started.elapsed(),
                    });
                }
                if signals::requested() {
                    return Err(NodeError::Stopped("a stop request".into()));
                }
                transport.wait(&got, Duration::from_millis(100))?;
            }
        }
        let t2 = now_ns();
        let rec = |h: &mut hdrhistogram::Histogram<u64>, v: u64| h.saturating_record(v.max(1));
        rec(&mut stats.round_time, t2 - t0);
        rec(&mut stats.exchange, last.saturating_sub(t1));
        rec(&mut stats.phases[1], t1 - t0);
        rec(&mut stats.phases[2], t2 - t1);
        stats.messages_published += 1;
        stats.bytes_published += msg_bytes;
        stats.rounds = t + 1;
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
