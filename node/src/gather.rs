//! Gathering one round's messages: the one wait loop of the round loop
//! and of the exchange-only bench rounds.
//!
//! Each neighbour's queue is drained in slot order; a message is checked
//! against what the round expects, then handed, straight from the
//! transport's buffer, to the caller's `take` (absorb it into the agent,
//! or check the bench pattern). Left-overs of abandoned experiments are
//! dropped, an abort notice ends the round, anything else that breaks the
//! protocol fails it. Between drains the transport waits, in slices short
//! enough to see a stop request; every wait has a deadline.
//!
//! On a modelled network (`[network]`) the round completes only when the
//! link model says the last message has arrived: each message is still
//! used at once, straight from the buffer; the gate replays the sender's
//! links from the header (send time, size) to get this agent's modelled
//! arrival, and sleeps on an absolute timer until the latest one. The
//! gate sees only headers, so every transport honours it the same way.

use crate::clock::{now_ns, sleep_until_ns};
use crate::runtime::{NodeError, stopped};
use crate::signals;
use crate::stats::AgentStats;
use crate::transport::Transport;
use shared::clock_offset::to_local;
use shared::compress::FORMAT_VERSION;
use shared::config::Plan;
use shared::links::Incoming;
use shared::wire::{Expected, HEADER_LEN, MAGIC, MessageHeader, ProtocolError};
use std::cmp::Ordering;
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
    /// Wire bytes of one full message (the round's deadline allows for
    /// it).
    pub msg_bytes: u64,
    /// Which experiments were abandoned (their left-overs are dropped).
    pub aborted: &'a [bool],
    /// The deadline of the whole round.
    pub timeout: Duration,
    /// The graph changes from round to round: a neighbour's messages that
    /// are not for this agent (sent while the edge was down, or to another
    /// neighbour alone) are dropped.
    pub changing: bool,
    /// Per slot: that neighbour's clock minus this agent's, ns (0 on this
    /// host; measured for one on another host). Its send times are moved
    /// onto this agent's clock before any latency or arrival is taken.
    pub clock: &'a [i64],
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

/// What one received message turned out to be.
enum Seen {
    /// The expected message; taken.
    Taken {
        recv_ns: u64,
        done_ns: u64,
        sent_ns: u64,
        bytes: u64,
    },
    /// Left over from an experiment already abandoned; dropped.
    Stale,
    /// The sender abandons the current experiment.
    Abort,
    /// Breaks the protocol; not used.
    Bad(ProtocolError),
}

fn classify(
    h: MessageHeader,
    payload: &[u8],
    sender: usize,
    r: &Round,
    want: &Expected,
    take: impl FnOnce(&[u8]) -> Result<(), ProtocolError>,
) -> Seen {
    let e = r.experiment;
    if h.is_abort() {
        return match (h.experiment as usize).cmp(&e) {
            Ordering::Equal => Seen::Abort,
            // a late notice of an experiment already left behind
            Ordering::Less => Seen::Stale,
            Ordering::Greater => Seen::Bad(ProtocolError::Experiment {
                expected: e as u32,
                got: h.experiment,
            }),
        };
    }
    let exp = h.experiment as usize;
    let left = r.aborted.get(exp) == Some(&true) || r.changing;
    if exp < e && left && h.sender == sender as u32 {
        // left in the queue by an aborted experiment, or on a changing
        // graph by any earlier one (this agent took all that was its own)
        return Seen::Stale;
    }
    if r.changing && exp == e && not_for(h, r.agent, want) {
        return Seen::Stale;
    }
    if let Err(err) = h.check(want, payload.len()) {
        return Seen::Bad(err);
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

/// On a changing graph: whether `h`, a well-formed message of the current
/// experiment from the expected sender, is one the sender meant for other
/// neighbours. Ours for this round comes before anything of a later
/// round, so a later round is never dropped (it fails the check).
fn not_for(h: MessageHeader, agent: usize, want: &Expected) -> bool {
    if h.magic != MAGIC || h.version != FORMAT_VERSION || h.sender != want.sender {
        return false;
    }
    let mine = Some(agent as u32);
    match h.recipient() {
        Some(_) if h.recipient() != mine => h.round <= want.round,
        // ours, or a shared one for this round where ours is its own
        Some(_) => false,
        None => h.round < want.round || (h.round == want.round && want.recipient == mine),
    }
}

/// Waits for every neighbour's round-`r.round` message; `got` (one flag
/// per slot) marks the slots taken, and comes in with the slots not to
/// wait for (edges down this round) already marked. `want(slot)` says
/// what the message of that slot's sender must be; `take(slot, payload)`
/// uses it. With
/// `links`, the round completes at the latest modelled arrival.
pub fn gather<T: Transport>(
    transport: &mut T,
    r: &Round,
    mut links: Option<&mut Incoming>,
    got: &mut [bool],
    stats: &mut AgentStats,
    want: impl Fn(usize) -> Expected,
    mut take: impl FnMut(usize, &[u8]) -> Result<(), ProtocolError>,
) -> Result<Gathered, NodeError> {
    let nb = r.neighbors;
    let deg = nb.len();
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
            let expected = want(slot);
            loop {
                let seen = transport.receive(slot, |h, payload| {
                    classify(h, payload, sender, r, &expected, |p| take(slot, p))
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
            let last_ns = gate(arrival_ns)?.max(last_ns);
            return Ok(Gathered::Complete { last_ns, decode_ns });
        }
        if signals::requested() {
            return Err(stopped());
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
pub(crate) fn gate(arrival_ns: u64) -> Result<u64, NodeError> {
    loop {
        let now = now_ns();
        if now >= arrival_ns {
            return Ok(now);
        }
        if signals::requested() {
            return Err(stopped());
        }
        sleep_until_ns(arrival_ns.min(now + POLL_SLICE.as_nanos() as u64));
    }
}
