//! The round loop of one agent process, generic over its transport.
//!
//! Per round: gradient, encode straight into the outgoing buffer, send,
//! gather every neighbour's round-k message (absorbing each as it arrives,
//! straight from the transport's buffer), step. A neighbour may be one
//! round ahead; its next message simply waits in the transport until this
//! agent reads it in the next round, so nothing is held, dropped or
//! overwritten. Every wait has a deadline.

use crate::clock::now_ns;
use crate::gather::{Gathered, Round, gather, round_timeout};
use crate::signals;
use crate::stats::AgentStats;
use crate::telemetry::{self, Head, Status, TelemetrySink, kind};
use crate::transport::{Transport, TransportError};
use shared::algorithm::{Agent, AgentSetup, StepError};
use shared::config::Plan;
use shared::dynamics::RoundGraph;
use shared::links::Incoming;
use shared::wire::{Expected, HEADER_LEN, MessageHeader, ProtocolError};
use std::time::Duration;
use thiserror::Error;

/// Why an agent process stopped early.
#[derive(Debug, Error)]
pub enum NodeError {
    /// A neighbour sent something that breaks the protocol; it was not used.
    #[error(
        "protocol error: message from agent {sender} for experiment {experiment}, round {round}: {source}"
    )]
    Protocol {
        sender: usize,
        experiment: usize,
        round: u64,
        source: ProtocolError,
    },
    /// A neighbour did not send in time.
    #[error(
        "timed out after {waited:.1?} waiting for the round-{round} message of experiment {experiment} from agent(s) {missing:?}"
    )]
    Timeout {
        missing: Vec<usize>,
        experiment: usize,
        round: u64,
        waited: Duration,
    },
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    /// A stop was requested.
    #[error("stopped: {0}")]
    Stopped(String),
    /// The agent could not be set up.
    #[error("{0}")]
    Setup(String),
}

/// The error of a stop request, naming what asked.
pub(crate) fn stopped() -> NodeError {
    NodeError::Stopped(match signals::signal() {
        Some(libc::SIGTERM) => "SIGTERM".into(),
        Some(libc::SIGINT) => "SIGINT".into(),
        Some(s) => format!("signal {s}"),
        None => "the orchestrator went away".into(),
    })
}

/// Runs every experiment of `plan` as agent `id`.
pub fn run<T: Transport>(
    plan: &Plan,
    id: usize,
    transport: &mut T,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let startup = Duration::from_millis(plan.config.runtime.startup_timeout_ms);
    transport.connect(startup)?;
    sink.connect(startup)?;
    let head = |kind, experiment: usize| Head {
        kind,
        agent: id as u32,
        experiment: experiment as u32,
        ..Head::default()
    };
    sink.send(head(kind::READY, 0), 0, &mut |_| {})?;
    crate::control::wait_for_go(startup).map_err(|e| {
        if signals::requested() {
            stopped()
        } else {
            NodeError::Setup(e)
        }
    })?;
    let local = plan.local_problem(id);
    let x0 = plan.initial_point(id);
    let nb = plan.graph.neighbors(id).to_vec();
    // neighbours' clocks, as the start signal gave them
    let clock = crate::control::clock_deltas(&nb);
    let mut stats = AgentStats::new(&nb);
    let mut scratch = Vec::new();
    let mut aborted = vec![false; plan.experiments.len()];
    let mut got = vec![false; nb.len()];
    // a changing graph: this round's edges, whom each message is for, and
    // what each neighbour's message to this agent is
    let changing = plan.changing_graph();
    let mut round_graph = RoundGraph::new();
    let mut to = vec![false; nb.len()];
    let mut recipient: Vec<Option<u32>> = vec![None; nb.len()];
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
        let len = agent.payload_len();
        let msg_bytes = (HEADER_LEN + len) as u64;
        let nominal = agent.nominal_bits();
        let (codec, wire) = (agent.codec(), agent.wire_float());
        let skips = spec.params.trigger.is_some();
        let want = move |sender: usize, round: u64, recipient: Option<u32>, skips| Expected {
            sender: sender as u32,
            experiment: e as u32,
            round,
            codec,
            payload_len: len,
            wire,
            recipient,
            skips,
        };
        let (mut bits, mut wire_bytes, mut skipped) = (0u64, 0u64, 0u64);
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
            if signals::requested() {
                return Err(stopped());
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
                    t1 = crate::gather::gate(t1 + extra)?;
                }
            }
            let header = MessageHeader::new(id as u32, e as u32, t, codec, wire, len, 0);
            let mut ledger = Ledger::default();
            let sent = match changing {
                None => send_one(transport, &mut agent, header, None, None, &mut ledger)?,
                Some(_) => send_round(transport, &mut agent, header, &mut to, &mut ledger)?,
            };
            if let Err(err) = sent {
                divergence = Some(err);
                send_abort(transport, id, e, t, codec)?;
                status = Status::Diverged;
                break;
            }
            let t2 = now_ns();
            bits += nominal * ledger.full;
            wire_bytes += ledger.bytes(msg_bytes);
            skipped += ledger.skipped;
            stats.messages_published += ledger.full + ledger.skipped;
            stats.bytes_published += ledger.bytes(msg_bytes);
            let round = Round {
                agent: id,
                neighbors: &nb,
                experiment: e,
                round: t,
                msg_bytes,
                aborted: &aborted,
                timeout: round_timeout(plan, slowest, msg_bytes),
                changing: changing.is_some(),
                clock: &clock,
            };
            for (s, g) in got.iter_mut().enumerate() {
                // a down edge: nothing to wait for
                *g = !agent.edge_up(s);
                recipient[s] = (!agent.receives_shared(s)).then_some(id as u32);
            }
            let g = gather(
                transport,
                &round,
                incoming.as_mut(),
                &mut got,
                &mut stats,
                |slot| want(nb[slot], t, recipient[slot], skips),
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
                    bits,
                    wire_bytes,
                    time_ns: t4,
                    skipped,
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
            bits,
            wire_bytes,
            skipped,
            ..head(kind::DONE, e)
        };
        telemetry::send_done(sink, done, &stats, &mut scratch)?;
    }
    transport.finish(startup)?;
    sink.send(head(kind::FINISHED, plan.experiments.len()), 0, &mut |_| {})?;
    Ok(())
}

/// The messages of one round: full ones, and ones the event trigger
/// suppressed (a header alone).
#[derive(Debug, Default, Clone, Copy)]
struct Ledger {
    full: u64,
    skipped: u64,
}

impl Ledger {
    /// Wire bytes, for full messages of `msg_bytes`.
    fn bytes(&self, msg_bytes: u64) -> u64 {
        self.full * msg_bytes + self.skipped * HEADER_LEN as u64
    }
}

/// Sends one message: the shared one (`edge: None`) or split edge
/// `edge`'s own, to the slots `to` marks (`None`: every neighbour); a
/// header alone flagged "no update" if the trigger suppresses it.
fn send_one<T: Transport>(
    transport: &mut T,
    agent: &mut Agent,
    header: MessageHeader,
    edge: Option<usize>,
    to: Option<&[bool]>,
    ledger: &mut Ledger,
) -> Result<Result<(), StepError>, NodeError> {
    let suppressed = match edge {
        None => agent.suppresses(),
        Some(s) => agent.suppresses_edge(s),
    };
    if suppressed {
        ledger.skipped += 1;
        let h = header.skipped();
        let nothing = |_: &mut [u8]| Ok::<(), StepError>(());
        return Ok(match to {
            None => transport.send(h, 0, nothing)?,
            Some(to) => transport.send_to(h, 0, to, nothing)?,
        });
    }
    ledger.full += 1;
    let len = agent.payload_len();
    let fill = |buf: &mut [u8]| match edge {
        None => agent.encode(buf),
        Some(s) => agent.encode_edge(s, buf),
    };
    Ok(match to {
        None => transport.send(header, len, fill)?,
        Some(to) => transport.send_to(header, len, to, fill)?,
    })
}

/// Sends round `header.round`'s messages on a changing graph: the shared
/// one to the neighbours whose edge uses it, then one of its own to each
/// split edge that is up. `to` is scratch, one flag per slot.
fn send_round<T: Transport>(
    transport: &mut T,
    agent: &mut Agent,
    header: MessageHeader,
    to: &mut [bool],
    ledger: &mut Ledger,
) -> Result<Result<(), StepError>, NodeError> {
    if agent.sends_shared() {
        for (s, t) in to.iter_mut().enumerate() {
            *t = agent.edge_up(s) && agent.receives_shared(s);
        }
        if let Err(e) = send_one(transport, agent, header, None, Some(to), ledger)? {
            return Ok(Err(e));
        }
    }
    for k in 0..agent.edge_targets().len() {
        let s = agent.edge_targets()[k];
        to.fill(false);
        to[s] = true;
        let h = header.to_one(agent.neighbor(s) as u32);
        if let Err(e) = send_one(transport, agent, h, Some(s), Some(to), ledger)? {
            return Ok(Err(e));
        }
    }
    Ok(Ok(()))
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
