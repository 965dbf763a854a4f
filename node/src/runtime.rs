//! The round loop of one agent process, generic over its transport.
//!
//! Per round: gradient; the messages the round protocol
//! (`shared::round::Protocol`, the one the in-process engine follows)
//! says to send, each encoded straight into the outgoing buffer; gather
//! every message it says to expect (absorbing each as it arrives,
//! straight from the transport's buffer); step. This loop decides none of
//! the round's rules: it moves bytes and waits. A neighbour may be one
//! round ahead; its next message simply waits in the transport until this
//! agent reads it in the next round, so nothing is held, dropped or
//! overwritten. Every wait has a deadline.

use crate::clock::now_ns;
use crate::control::Control;
use crate::error::{NodeError, stopped};
use crate::gather::{Gathered, Round, gather, round_timeout};
use crate::stats::AgentStats;
use crate::telemetry::{self, Head, Status, TelemetrySink, kind};
use crate::transport::Transport;
use shared::algorithm::{Agent, AgentSetup, StepError};
use shared::config::Plan;
use shared::dynamics::RoundGraph;
use shared::links::Incoming;
use shared::round::{Ledger, Protocol, Recipients};
use shared::wire::{MessageHeader, ProtocolError};
use std::time::Duration;

/// Runs every experiment of `plan` as agent `id`.
pub fn run<T: Transport>(
    plan: &Plan,
    id: usize,
    control: &Control,
    transport: &mut T,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let startup = Duration::from_millis(plan.config.runtime.startup_timeout_ms);
    let stop = control.stop();
    transport.connect(startup)?;
    sink.connect(startup)?;
    let head = |kind, experiment: usize| Head {
        kind,
        agent: id as u32,
        experiment: experiment as u32,
        ..Head::default()
    };
    sink.send(head(kind::READY, 0), 0, &mut |_| {})?;
    control.wait_for_go(startup)?;
    let local = plan.local_problem(id);
    let x0 = plan.initial_point(id);
    let nb = plan.graph.neighbors(id).to_vec();
    // neighbours' clocks, as the start signal gave them
    let clock = control.clock_deltas(&nb);
    let mut stats = AgentStats::new(&nb);
    let mut scratch = Vec::new();
    let mut aborted = vec![false; plan.experiments.len()];
    let mut got = vec![false; nb.len()];
    let mut want = Vec::with_capacity(nb.len());
    // a changing graph: this round's edges
    let changing = plan.changing_graph();
    let mut round_graph = RoundGraph::new();
    let mut slowest = Duration::ZERO;
    let rounds = plan.rounds();
    let log_every = plan.config.log_every;
    let logs = |r: u64| r.is_multiple_of(log_every) || r == rounds;
    for (e, spec) in plan.experiments.iter().enumerate() {
        let mut agent = Agent::new(AgentSetup {
            id,
            graph: &plan.graph,
            spec,
            local: local.clone(),
            x0: &x0,
            oracle: plan.problem.oracle,
            seed: plan.config.seed,
            wire: plan.config.wire_float,
            changing_graph: plan.changing_graph().is_some(),
        })
        .map_err(NodeError::Setup)?;
        stats.reset();
        let skips = spec.params.trigger.is_some();
        let mut protocol = Protocol::new(&agent, e, skips, changing.is_some());
        let msg_bytes = protocol.msg_bytes();
        let codec = agent.codec();
        let mut ledger = Ledger::default();
        let mut incoming = plan
            .network
            .as_ref()
            .map(|net| Incoming::new(net, id, &nb, |j| plan.graph.neighbors(j), e));
        let exp_start = now_ns();
        // the iterate after a round: the round's counts in the head
        let iterate = |sink: &mut dyn TelemetrySink, agent: &Agent, counts: Head| {
            let x = agent.x();
            sink.send(
                Head {
                    kind: kind::ITERATE,
                    ..counts
                },
                x.len() * 8,
                &mut |out| telemetry::write_iterate(x, out),
            )
        };
        let start = Head {
            time_ns: exp_start,
            ..head(kind::ITERATE, e)
        };
        iterate(sink, &agent, start)?;
        let mut status = Status::Ok;
        let mut divergence: Option<StepError> = None;
        for t in 0..rounds {
            if stop.requested() {
                return Err(stopped(stop));
            }
            let t0 = now_ns();
            if let Some(d) = changing {
                round_graph.derive(&plan.graph, d, t);
                agent.enter_round(&round_graph);
            }
            agent.compute_gradient();
            let mut t1 = now_ns();
            if let Some(d) = &plan.dynamics {
                // a straggler computes longer: it sleeps the extra time, to
                // an absolute instant, before it sends
                let extra = d.straggler_extra_ns(id, t, t1 - t0);
                if extra > 0 {
                    t1 = crate::gather::gate(t1 + extra, stop)?;
                }
            }
            let sent = protocol.send(&mut agent, t, |out, fill| {
                let len = out.header.payload_len as usize;
                match out.to {
                    Recipients::All => transport.send(out.header, len, fill),
                    Recipients::Slots(to) => transport.send_to(out.header, len, to, fill),
                }
            })?;
            let sent = match sent {
                Ok(sent) => sent,
                Err(err) => {
                    divergence = Some(err);
                    send_abort(transport, id, e, t, codec)?;
                    status = Status::Diverged;
                    break;
                }
            };
            let t2 = now_ns();
            ledger.add(sent);
            stats.messages_published += sent.messages();
            stats.bytes_published += sent.wire_bytes;
            let round = Round {
                agent: id,
                neighbors: &nb,
                experiment: e,
                round: t,
                aborted: &aborted,
                timeout: round_timeout(plan, slowest, msg_bytes),
                changing: changing.is_some(),
                clock: &clock,
                stop,
            };
            protocol.expect(&agent, t, &mut want);
            let g = gather(
                transport,
                &round,
                incoming.as_mut(),
                &want,
                &mut got,
                &mut stats,
                |slot, payload| agent.absorb(slot, payload).map_err(ProtocolError::Decode),
            )?;
            let (last_ns, decode_ns) = match g {
                Gathered::Complete { last_ns, decode_ns } => (last_ns, decode_ns),
                Gathered::Aborted { .. } => {
                    send_abort(transport, id, e, t, codec)?;
                    status = Status::Aborted;
                    break;
                }
            };
            if let Err(err) = agent.finish_round() {
                divergence = Some(err);
                send_abort(transport, id, e, t + 1, codec)?;
                status = Status::Diverged;
                break;
            }
            let t4 = now_ns();
            let exchange = last_ns.saturating_sub(t2);
            let rec = |h: &mut hdrhistogram::Histogram<u64>, v: u64| h.saturating_record(v.max(1));
            rec(&mut stats.round_time, t4 - t0);
            rec(&mut stats.exchange, exchange);
            rec(&mut stats.phases[0], t1 - t0);
            rec(&mut stats.phases[1], t2 - t1);
            rec(&mut stats.phases[2], exchange.saturating_sub(decode_ns));
            rec(&mut stats.phases[3], decode_ns);
            rec(&mut stats.phases[4], t4.saturating_sub(last_ns));
            stats.rounds = t + 1;
            slowest = slowest.max(Duration::from_nanos(t4 - t0));
            if logs(t + 1) {
                let degree = match changing {
                    Some(_) => round_graph.degree(id),
                    None => nb.len(),
                };
                let counts = Head {
                    round: t + 1,
                    bits: ledger.bits,
                    wire_bytes: ledger.wire_bytes,
                    time_ns: t4,
                    skipped: ledger.skipped,
                    degree: degree as u64,
                    ..start
                };
                iterate(sink, &agent, counts)?;
            }
        }
        if status != Status::Ok {
            aborted[e] = true;
        }
        if let Some(err) = &divergence {
            let text = err.to_string();
            sink.send(
                Head {
                    round: agent.round() + 1,
                    ..head(kind::DIVERGED, e)
                },
                text.len(),
                &mut |out| out.copy_from_slice(text.as_bytes()),
            )?;
        }
        stats.wall_ns = now_ns() - exp_start;
        stats.peak_rss_kib = crate::stats::peak_rss_kib();
        let done = Head {
            status: status as u32,
            round: stats.rounds,
            bits: ledger.bits,
            wire_bytes: ledger.wire_bytes,
            skipped: ledger.skipped,
            ..head(kind::DONE, e)
        };
        telemetry::send_done(sink, done, &stats, &mut scratch)?;
    }
    transport.finish(startup)?;
    sink.send(head(kind::FINISHED, plan.experiments.len()), 0, &mut |_| {})?;
    Ok(())
}

fn send_abort<T: Transport>(
    transport: &mut T,
    id: usize,
    e: usize,
    round: u64,
    codec: shared::compress::CodecId,
) -> Result<(), NodeError> {
    let h = MessageHeader::abort(id as u32, e as u32, round, codec);
    transport
        .send(h, 0, |_| Ok::<(), ()>(()))?
        .expect("an empty payload cannot fail");
    Ok(())
}
