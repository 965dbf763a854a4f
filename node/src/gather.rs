//! Gathering one round's messages: the one wait loop of the round loop
//! and of the exchange-only bench rounds.
//!
//! Each neighbour's queue is drained in slot order; a message is
//! classified by the protocol's rules (`shared::round::classify`, the
//! same the in-process engine applies), then handed, straight from the
//! transport's buffer, to the caller's `take` (absorb it into the agent,
//! or check the bench pattern). Stale left-overs are dropped, an abort
//! notice ends the round, anything else that breaks the protocol fails
//! it. Only the waiting is this module's. Between drains the transport waits, in slices short
//! enough to see a stop request; every wait has a deadline.
//!
//! On a modelled network (`[network]`) the round completes only when the
//! link model says the last message has arrived: each message is still
//! used at once, straight from the buffer; the gate replays the sender's
//! links from the header (send time, size) to get this agent's modelled
//! arrival, and sleeps on an absolute timer until the latest one. The
//! gate sees only headers, so every transport honours it the same way.

use crate::clock::{now_ns, sleep_until_ns};
use crate::error::{NodeError, stopped};
use crate::stats::AgentStats;
use crate::stop::Stop;
use crate::transport::Transport;
use shared::clock_offset::to_local;
use shared::config::Plan;
use shared::links::Incoming;
use shared::round::{Receiver, Verdict, classify};
use shared::wire::{Expected, HEADER_LEN, MessageHeader, ProtocolError};
use std::time::{Duration, Instant};

/// The longest a wait polls before re-checking for a stop request.
pub const POLL_SLICE: Duration = Duration::from_millis(100);

/// How long a round may wait for its messages: the configured
/// `round_timeout_ms`, else 5 s plus four times the slowest round so far;
/// on a modelled network, plus four times the longest a round's messages
/// of `msg_bytes` can take on it (a neighbour may be sleeping that long),
/// and four times a straggler's longest delay.
pub fn round_timeout(plan: &Plan, slowest: Duration, msg_bytes: u64) -> Duration {
    let base = plan
        .config
        .runtime
        .round_timeout_ms
        .map(Duration::from_millis)
        .unwrap_or(Duration::from_secs(5) + slowest * 4);
    let links = plan
        .network
        .as_ref()
        .map_or(0, |n| n.round_bound_ns(&plan.graph, msg_bytes));
    // a straggler neighbour may sleep its delay before it sends
    let straggler = plan
        .dynamics
        .as_ref()
        .map_or(0, |d| d.straggler_delay_bound_ns());
    base + Duration::from_nanos(links.saturating_add(straggler).saturating_mul(4))
}

/// One round's wait: whose messages, for what, and for how long.
#[derive(Debug)]
pub struct Round<'a> {
    /// This agent (named in the "still waiting" warning).
    pub agent: usize,
    /// Its neighbours, in slot order.
    pub neighbors: &'a [usize],
    /// The current experiment.
    pub experiment: usize,
    /// The current round.
    pub round: u64,
    /// Which experiments were abandoned (their left-overs are dropped).
    pub aborted: &'a [bool],
    /// The deadline of the whole round.
    pub timeout: Duration,
    /// The graph changes from round to round (see
    /// [`shared::round::Receiver::changing`]).
    pub changing: bool,
    /// Per slot: that neighbour's clock minus this agent's, ns (0 on this
    /// host; measured for one on another host). Its send times are moved
    /// onto this agent's clock before any latency or arrival is taken.
    pub clock: &'a [i64],
    /// The agent's stop token, polled between waits.
    pub stop: &'a Stop,
}

/// How a round's wait ended.
#[derive(Debug)]
pub enum Gathered {
    /// Every neighbour's message was taken. `last_ns` is when the last
    /// one was done; `decode_ns` the time spent in `take`.
    Complete { last_ns: u64, decode_ns: u64 },
    /// Neighbour `sender` abandons the experiment.
    Aborted { sender: usize },
}

/// What one received message turned out to be, once classified.
enum Seen {
    /// The expected message; taken.
    Taken {
        recv_ns: u64,
        done_ns: u64,
        sent_ns: u64,
        bytes: u64,
    },
    /// Left over from an earlier experiment, or for other neighbours;
    /// dropped.
    Stale,
    /// The sender abandons the current experiment.
    Abort,
    /// Breaks the protocol; not used.
    Bad(ProtocolError),
}

impl Round<'_> {
    /// This agent as the protocol's rules see it.
    fn receiver(&self) -> Receiver<'_> {
        Receiver {
            agent: self.agent,
            experiment: self.experiment,
            aborted: self.aborted,
            changing: self.changing,
        }
    }
}

/// Classifies `h` by the protocol's rules and takes the expected message.
fn see(
    h: MessageHeader,
    payload: &[u8],
    r: &Round,
    want: &Expected,
    take: impl FnOnce(&[u8]) -> Result<(), ProtocolError>,
) -> Seen {
    match classify(&h, payload.len(), want, &r.receiver()) {
        Verdict::Stale => return Seen::Stale,
        Verdict::Abort => return Seen::Abort,
        Verdict::Bad(err) => return Seen::Bad(err),
        Verdict::Use => {}
    }
    let recv_ns = now_ns();
    // "no update" (an event trigger): nothing to absorb, the receiver
    // keeps its copy of the sender
    if !h.is_skip()
        && let Err(err) = take(payload)
    {
        return Seen::Bad(err);
    }
    Seen::Taken {
        recv_ns,
        done_ns: now_ns(),
        sent_ns: h.send_time_ns,
        bytes: (HEADER_LEN + payload.len()) as u64,
    }
}

/// Waits for every message `want` lists (one entry per slot, `None`
/// where nothing comes this round: the protocol's
/// [`shared::round::Protocol::expect`]); `take(slot, payload)` uses each.
/// `got` is scratch, one flag per slot, marking the slots taken. With
/// `links`, the round completes at the latest modelled arrival.
#[allow(clippy::too_many_arguments)]
pub fn gather<T: Transport>(
    transport: &mut T,
    r: &Round,
    mut links: Option<&mut Incoming>,
    want: &[Option<Expected>],
    got: &mut [bool],
    stats: &mut AgentStats,
    mut take: impl FnMut(usize, &[u8]) -> Result<(), ProtocolError>,
) -> Result<Gathered, NodeError> {
    let nb = r.neighbors;
    let deg = nb.len();
    for (g, w) in got.iter_mut().zip(want) {
        *g = w.is_none();
    }
    let mut have = got.iter().filter(|&&g| g).count();
    let mut decode_ns = 0;
    let mut last_ns = now_ns();
    let mut arrival_ns = 0;
    let start = Instant::now();
    let mut warned = false;
    loop {
        for slot in 0..deg {
            if got[slot] {
                continue;
            }
            let sender = nb[slot];
            let Some(expected) = &want[slot] else {
                continue;
            };
            loop {
                let seen = transport.receive(slot, |h, payload| {
                    see(h, payload, r, expected, |p| take(slot, p))
                })?;
                match seen {
                    None => break,
                    Some(Seen::Stale) => continue,
                    Some(Seen::Abort) => return Ok(Gathered::Aborted { sender }),
                    Some(Seen::Bad(source)) => {
                        return Err(NodeError::Protocol {
                            sender,
                            experiment: r.experiment,
                            round: r.round,
                            source,
                        });
                    }
                    Some(Seen::Taken {
                        recv_ns,
                        done_ns,
                        sent_ns,
                        bytes,
                    }) => {
                        let delta = r.clock.get(slot).copied().unwrap_or(0);
                        let sent_here = to_local(sent_ns, delta);
                        if let Some(l) = links.as_deref_mut() {
                            let a = l.arrival(slot, r.round, sent_here.unwrap_or(0), bytes);
                            arrival_ns = arrival_ns.max(a);
                        }
                        decode_ns += done_ns - recv_ns;
                        last_ns = done_ns;
                        match sent_here {
                            Some(sent) => stats.record_message(slot, sent, recv_ns),
                            // sent before this clock began: an anomaly
                            None => stats.clock_anomalies += 1,
                        }
                        stats.bytes_received[slot] += bytes;
                        got[slot] = true;
                        have += 1;
                        break;
                    }
                }
            }
        }
        if have == deg {
            let last_ns = gate(arrival_ns, r.stop)?.max(last_ns);
            return Ok(Gathered::Complete { last_ns, decode_ns });
        }
        if r.stop.requested() {
            return Err(stopped(r.stop));
        }
        let missing = || (0..deg).filter(|&s| !got[s]).map(|s| nb[s]);
        let waited = start.elapsed();
        if waited >= Duration::from_secs(1) && !warned {
            warned = true;
            eprintln!(
                "agent {}: still waiting after {waited:.1?} for the round-{} message of experiment {} from agent(s) {:?} (deadline {:.1?})",
                r.agent,
                r.round,
                r.experiment,
                missing().collect::<Vec<_>>(),
                r.timeout
            );
        }
        if waited >= r.timeout {
            return Err(NodeError::Timeout {
                missing: missing().collect(),
                experiment: r.experiment,
                round: r.round,
                waited,
            });
        }
        transport.wait(got, (r.timeout - waited).min(POLL_SLICE))?;
    }
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `arrival_ns`, in slices that
/// see a stop request; returns the time it woke.
pub(crate) fn gate(arrival_ns: u64, stop: &Stop) -> Result<u64, NodeError> {
    loop {
        let now = now_ns();
        if now >= arrival_ns {
            return Ok(now);
        }
        if stop.requested() {
            return Err(stopped(stop));
        }
        sleep_until_ns(arrival_ns.min(now + POLL_SLICE.as_nanos() as u64));
    }
}
