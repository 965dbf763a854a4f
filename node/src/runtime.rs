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
use crate::stop::Stop;
use crate::telemetry::{self, Head, Status, TelemetrySink, kind};
use crate::transport::Transport;
use shared::algorithm::{Agent, AgentSetup, StepError};
use shared::compress::CodecId;
use shared::config::Plan;
use shared::dynamics::RoundGraph;
use shared::links::Incoming;
use shared::problem::LocalProblem;
use shared::round::{Ledger, Protocol, Recipients};
use shared::wire::{Expected, MessageHeader, ProtocolError};
use std::sync::Arc;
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
    connect_and_wait_for_start(id, control, transport, sink, startup)?;
    let mut agent = AgentRun::new(plan, id, control);
    for e in 0..plan.experiments.len() {
        agent.experiment(e, transport, sink)?;
    }
    transport.finish(startup)?;
    sink.send(
        head(id, kind::FINISHED, plan.experiments.len()),
        0,
        &mut |_| {},
    )?;
    Ok(())
}

/// Connects to the neighbours and the orchestrator, reports ready, and
/// waits for the start signal (sent once every agent is ready).
fn connect_and_wait_for_start<T: Transport>(
    id: usize,
    control: &Control,
    transport: &mut T,
    sink: &mut dyn TelemetrySink,
    startup: Duration,
) -> Result<(), NodeError> {
    transport.connect(startup)?;
    sink.connect(startup)?;
    sink.send(head(id, kind::READY, 0), 0, &mut |_| {})?;
    control.wait_for_go(startup)
}

/// A telemetry head of agent `id` in `experiment`.
pub(crate) fn head(id: usize, kind: u32, experiment: usize) -> Head {
    Head {
        kind,
        agent: id as u32,
        experiment: experiment as u32,
        ..Head::default()
    }
}

/// What one agent carries from round to round and experiment to
/// experiment: its data, neighbours, statistics and scratch buffers.
struct AgentRun<'a> {
    plan: &'a Plan,
    id: usize,
    stop: &'a Stop,
    local: Arc<LocalProblem>,
    x0: Vec<f64>,
    nb: Vec<usize>,
    /// Neighbours' clocks, as the start signal gave them.
    clock: Vec<i64>,
    stats: AgentStats,
    scratch: Vec<u8>,
    /// Per experiment: it was abandoned (its left-overs are dropped).
    aborted: Vec<bool>,
    got: Vec<bool>,
    want: Vec<Option<Expected>>,
    /// A changing graph: this round's edges.
    round_graph: RoundGraph,
    slowest: Duration,
}

/// One experiment's state.
struct Experiment {
    e: usize,
    agent: Agent,
    protocol: Protocol,
    msg_bytes: u64,
    codec: CodecId,
    ledger: Ledger,
    incoming: Option<Incoming>,
    /// The experiment's start: the head every iterate of it extends.
    start: Head,
}

/// Why an experiment ended before its last round.
enum Ended {
    /// This agent's step failed.
    Diverged(StepError),
    /// A neighbour abandoned the experiment.
    Aborted,
}

/// When a round's phases ended, ns.
struct Times {
    start: u64,
    gradient: u64,
    encoded: u64,
    last_message: u64,
    decode: u64,
    end: u64,
}

impl<'a> AgentRun<'a> {
    fn new(plan: &'a Plan, id: usize, control: &'a Control) -> Self {
        let nb = plan.graph.neighbors(id).to_vec();
        Self {
            plan,
            id,
            stop: control.stop(),
            local: plan.local_problem(id),
            x0: plan.initial_point(id),
            clock: control.clock_deltas(&nb),
            stats: AgentStats::new(&nb),
            scratch: Vec::new(),
            aborted: vec![false; plan.experiments.len()],
            got: vec![false; nb.len()],
            want: Vec::with_capacity(nb.len()),
            round_graph: RoundGraph::new(),
            slowest: Duration::ZERO,
            nb,
        }
    }

    /// Runs experiment `e` to its end, reporting it to `sink`.
    fn experiment<T: Transport>(
        &mut self,
        e: usize,
        transport: &mut T,
        sink: &mut dyn TelemetrySink,
    ) -> Result<(), NodeError> {
        let mut x = self.begin(e)?;
        send_iterate(sink, &x.agent, x.start)?;
        let mut ended = None;
        for t in 0..self.plan.rounds() {
            if self.stop.requested() {
                return Err(stopped(self.stop));
            }
            ended = self.round(&mut x, t, transport, sink)?;
            if ended.is_some() {
                break;
            }
        }
        self.end(&x, ended, sink)
    }

    /// The agent and protocol of experiment `e`, statistics reset.
    fn begin(&mut self, e: usize) -> Result<Experiment, NodeError> {
        let (plan, id) = (self.plan, self.id);
        let spec = &plan.experiments[e];
        let agent = Agent::new(AgentSetup {
            id,
            graph: &plan.graph,
            spec,
            local: self.local.clone(),
            x0: &self.x0,
            oracle: plan.problem.oracle,
            seed: plan.config.seed,
            wire: plan.config.wire_float,
            changing_graph: plan.changing_graph().is_some(),
        })
        .map_err(NodeError::Setup)?;
        self.stats.reset();
        let skips = spec.params.trigger.is_some();
        let protocol = Protocol::new(&agent, e, skips, plan.changing_graph().is_some());
        let incoming = plan
            .network
            .as_ref()
            .map(|net| Incoming::new(net, id, &self.nb, |j| plan.graph.neighbors(j), e));
        Ok(Experiment {
            e,
            msg_bytes: protocol.msg_bytes(),
            codec: agent.codec(),
            agent,
            protocol,
            ledger: Ledger::default(),
            incoming,
            start: Head {
                time_ns: now_ns(),
                ..head(id, kind::ITERATE, e)
            },
        })
    }

    /// Round `t`: gradient, send, gather, step, and its figures; what
    /// ended the experiment, if something did.
    fn round<T: Transport>(
        &mut self,
        x: &mut Experiment,
        t: u64,
        transport: &mut T,
        sink: &mut dyn TelemetrySink,
    ) -> Result<Option<Ended>, NodeError> {
        let start = now_ns();
        if let Some(d) = self.plan.changing_graph() {
            self.round_graph.derive(&self.plan.graph, d, t);
            x.agent.enter_round(&self.round_graph);
        }
        x.agent.compute_gradient();
        let gradient = self.straggle(t, start, now_ns())?;
        let sent = match send_round(x, t, transport)? {
            Ok(sent) => sent,
            Err(err) => {
                send_abort(transport, self.id, x.e, t, x.codec)?;
                return Ok(Some(Ended::Diverged(err)));
            }
        };
        let encoded = now_ns();
        x.ledger.add(sent);
        self.stats.messages_published += sent.messages();
        self.stats.bytes_published += sent.wire_bytes;
        let (last_message, decode) = match self.gather_round(x, t, transport)? {
            Gathered::Complete { last_ns, decode_ns } => (last_ns, decode_ns),
            Gathered::Aborted { .. } => {
                send_abort(transport, self.id, x.e, t, x.codec)?;
                return Ok(Some(Ended::Aborted));
            }
        };
        if let Err(err) = x.agent.finish_round() {
            send_abort(transport, self.id, x.e, t + 1, x.codec)?;
            return Ok(Some(Ended::Diverged(err)));
        }
        let times = Times {
            start,
            gradient,
            encoded,
            last_message,
            decode,
            end: now_ns(),
        };
        self.record(&times, t);
        if self.logs(t + 1) {
            self.log_iterate(x, t + 1, times.end, sink)?;
        }
        Ok(None)
    }

    /// A straggler computes longer: it sleeps its extra time, to an
    /// absolute instant, before it sends. Returns when its gradient
    /// phase ends.
    fn straggle(&self, t: u64, start: u64, gradient: u64) -> Result<u64, NodeError> {
        let Some(d) = &self.plan.dynamics else {
            return Ok(gradient);
        };
        match d.straggler_extra_ns(self.id, t, gradient - start) {
            0 => Ok(gradient),
            extra => crate::gather::gate(gradient + extra, self.stop),
        }
    }

    /// Waits for every message the protocol expects in round `t`,
    /// absorbing each as it arrives.
    fn gather_round<T: Transport>(
        &mut self,
        x: &mut Experiment,
        t: u64,
        transport: &mut T,
    ) -> Result<Gathered, NodeError> {
        let round = Round {
            agent: self.id,
            neighbors: &self.nb,
            experiment: x.e,
            round: t,
            aborted: &self.aborted,
            timeout: round_timeout(self.plan, self.slowest, x.msg_bytes),
            changing: self.plan.changing_graph().is_some(),
            clock: &self.clock,
            stop: self.stop,
        };
        x.protocol.expect(&x.agent, t, &mut self.want);
        let agent = &mut x.agent;
        gather(
            transport,
            &round,
            x.incoming.as_mut(),
            &self.want,
            &mut self.got,
            &mut self.stats,
            |slot, payload| agent.absorb(slot, payload).map_err(ProtocolError::Decode),
        )
    }

    /// Records round `t`'s phase times.
    fn record(&mut self, at: &Times, t: u64) {
        let s = &mut self.stats;
        let exchange = at.last_message.saturating_sub(at.encoded);
        let rec = |h: &mut hdrhistogram::Histogram<u64>, v: u64| h.saturating_record(v.max(1));
        rec(&mut s.round_time, at.end - at.start);
        rec(&mut s.exchange, exchange);
        rec(&mut s.phases[0], at.gradient - at.start);
        rec(&mut s.phases[1], at.encoded - at.gradient);
        rec(&mut s.phases[2], exchange.saturating_sub(at.decode));
        rec(&mut s.phases[3], at.decode);
        rec(&mut s.phases[4], at.end.saturating_sub(at.last_message));
        s.rounds = t + 1;
        self.slowest = self.slowest.max(Duration::from_nanos(at.end - at.start));
    }

    /// Whether the iterate after round `r` is logged.
    fn logs(&self, r: u64) -> bool {
        r.is_multiple_of(self.plan.config.log_every) || r == self.plan.rounds()
    }

    /// Sends the iterate after round `r` with the experiment's counts.
    fn log_iterate(
        &self,
        x: &Experiment,
        r: u64,
        time_ns: u64,
        sink: &mut dyn TelemetrySink,
    ) -> Result<(), NodeError> {
        let degree = match self.plan.changing_graph() {
            Some(_) => self.round_graph.degree(self.id),
            None => self.nb.len(),
        };
        let counts = Head {
            round: r,
            bits: x.ledger.bits,
            wire_bytes: x.ledger.wire_bytes,
            time_ns,
            skipped: x.ledger.skipped,
            degree: degree as u64,
            ..x.start
        };
        send_iterate(sink, &x.agent, counts)
    }

    /// Reports the experiment's end: its divergence, if any, then its
    /// statistics and DONE.
    fn end(
        &mut self,
        x: &Experiment,
        ended: Option<Ended>,
        sink: &mut dyn TelemetrySink,
    ) -> Result<(), NodeError> {
        let status = match &ended {
            None => Status::Ok,
            Some(Ended::Diverged(_)) => Status::Diverged,
            Some(Ended::Aborted) => Status::Aborted,
        };
        if status != Status::Ok {
            self.aborted[x.e] = true;
        }
        if let Some(Ended::Diverged(err)) = &ended {
            let text = err.to_string();
            let h = Head {
                round: x.agent.round() + 1,
                ..head(self.id, kind::DIVERGED, x.e)
            };
            sink.send(h, text.len(), &mut |out| {
                out.copy_from_slice(text.as_bytes())
            })?;
        }
        self.stats.wall_ns = now_ns() - x.start.time_ns;
        self.stats.peak_rss_kib = crate::stats::peak_rss_kib();
        let done = Head {
            status: status as u32,
            round: self.stats.rounds,
            bits: x.ledger.bits,
            wire_bytes: x.ledger.wire_bytes,
            skipped: x.ledger.skipped,
            ..head(self.id, kind::DONE, x.e)
        };
        telemetry::send_done(sink, done, &self.stats, &mut self.scratch)?;
        Ok(())
    }
}

/// The iterate after a round, the round's counts in its head.
fn send_iterate(
    sink: &mut dyn TelemetrySink,
    agent: &Agent,
    counts: Head,
) -> Result<(), NodeError> {
    let x = agent.x();
    sink.send(
        Head {
            kind: kind::ITERATE,
            ..counts
        },
        x.len() * 8,
        &mut |out| telemetry::write_iterate(x, out),
    )?;
    Ok(())
}

/// Sends round `t`'s messages as the protocol says: to all, or to some.
/// The inner error is the agent's step error (nothing more is sent).
fn send_round<T: Transport>(
    x: &mut Experiment,
    t: u64,
    transport: &mut T,
) -> Result<Result<Ledger, StepError>, NodeError> {
    let sent = x.protocol.send(&mut x.agent, t, |out, fill| {
        let len = out.header.payload_len as usize;
        match out.to {
            Recipients::All => transport.send(out.header, len, fill),
            Recipients::Slots(to) => transport.send_to(out.header, len, to, fill),
        }
    })?;
    Ok(sent)
}

fn send_abort<T: Transport>(
    transport: &mut T,
    id: usize,
    e: usize,
    round: u64,
    codec: CodecId,
) -> Result<(), NodeError> {
    let h = MessageHeader::abort(id as u32, e as u32, round, codec);
    transport
        .send(h, 0, |_| Ok::<(), ()>(()))?
        .expect("an empty payload cannot fail");
    Ok(())
}
