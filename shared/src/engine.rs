//! The in-process engine: every agent of an experiment in one thread,
//! driven through the same step code and the same wire encode/decode as
//! the process runtime.

use crate::algorithm::{Agent, AgentSetup, StepError};
use crate::config::Plan;
use crate::dynamics::RoundGraph;
use crate::graph::Graph;
use crate::links::{Compute, SenderLinks};
use crate::metrics::{TraceBuilder, TraceRow};
use crate::problem::{Optimum, OptimumError, Problem, find, given};
use crate::round::{Ledger, Protocol, Receiver, Verdict, classify};
use crate::wire::{Expected, MessageHeader, ProtocolError};
use std::ops::ControlFlow;
use thiserror::Error;

mod rows;

/// A plan with its data loaded and its optimum computed.
#[derive(Debug)]
pub struct Instance {
    /// The plan.
    pub plan: Plan,
    /// All agents' objectives.
    pub problem: Problem,
    /// Initial points.
    pub x0: Vec<Vec<f64>>,
    /// `x*` and `f*`.
    pub optimum: Optimum,
}

impl Instance {
    /// `r_0 = Σ_i ‖x_i,0 − x*‖²`, the residual at the initial points.
    pub fn initial_residual(&self) -> f64 {
        self.x0
            .iter()
            .flat_map(|x| x.iter().zip(&self.optimum.x_star))
            .map(|(v, s)| (v - s) * (v - s))
            .sum()
    }

    /// The residual target of `[report] target_residual`, a relative one
    /// resolved against [`Instance::initial_residual`].
    pub fn target_residual(&self) -> f64 {
        self.plan
            .config
            .report
            .target_residual
            .resolve(self.initial_residual())
    }

    /// Loads the data and finds the optimum: the lowest stationary point
    /// of descents from the mean initial point and, on a problem that may
    /// be nonconvex, from more starts (`problem.optimum`); or takes the
    /// `x*` of `problem.x_star_file` and measures it.
    pub fn new(plan: Plan) -> Result<Self, OptimumError> {
        Self::new_unless(plan, &|| false)
    }

    /// [`Instance::new`], abandoned with [`OptimumError::Interrupted`] as
    /// soon as `stop` says so: the search may take minutes on a large
    /// problem, and a stop request must not wait for it.
    pub fn new_unless(plan: Plan, stop: &(dyn Fn() -> bool + Sync)) -> Result<Self, OptimumError> {
        let problem = plan.global_problem();
        let x0: Vec<Vec<f64>> = (0..plan.agents()).map(|i| plan.initial_point(i)).collect();
        let spec = &plan.problem.optimum;
        let seed = plan.config.seed;
        let optimum = match &spec.given {
            Some(g) => given(&problem, g.x_star.clone(), &g.path, spec.tolerance, seed)?,
            None => {
                let scale = 1.0 / plan.problem.alpha.sqrt();
                find(&problem, &x0, &spec.rule(), seed, scale, stop)?
            }
        };
        Ok(Self {
            plan,
            problem,
            x0,
            optimum,
        })
    }

    /// Builds the agents of experiment `index`.
    pub fn agents(&self, index: usize) -> Result<Vec<Agent>, EngineError> {
        let plan = &self.plan;
        (0..plan.agents())
            .map(|i| {
                Agent::new(AgentSetup {
                    id: i,
                    graph: &plan.graph,
                    spec: &plan.experiments[index],
                    local: self.problem.locals[i].clone(),
                    x0: &self.x0[i],
                    oracle: plan.problem.oracle,
                    seed: plan.config.seed,
                    wire: plan.config.wire_float,
                    changing_graph: plan.changing_graph().is_some(),
                })
                .map_err(EngineError::Setup)
            })
            .collect()
    }

    /// Whether round `round` gets a trace row.
    pub fn logs_round(&self, round: u64) -> bool {
        round.is_multiple_of(self.plan.config.log_every) || round == self.plan.rounds()
    }
}

/// Why an experiment stopped early.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    /// An iterate became NaN or infinite.
    #[error(transparent)]
    Diverged(#[from] StepError),
    /// A message broke the protocol (never happens in-process unless a
    /// codec is broken).
    #[error("agent {receiver}: message from agent {sender} for round {round}: {source}")]
    Protocol {
        receiver: usize,
        sender: usize,
        round: u64,
        source: ProtocolError,
    },
    /// Agents could not be built.
    #[error(transparent)]
    Setup(crate::algorithm::SetupError),
    /// The observer asked to stop after round `round`.
    #[error("stopped after round {round}")]
    Stopped { round: u64 },
}

/// The in-process engine's modelled clock: only bookkeeping, beside the
/// agents' math. Each agent's round starts when its previous round ended;
/// it sends after its gradient and encode, decodes what it receives, and
/// steps once it holds every neighbour's message under the link model
/// (instant links without `[network]`). Computation is measured in this
/// engine, or `[network] compute_us` per round (then all of it before the
/// send, and the clock is deterministic). A straggler sends later by its
/// extra time (`Dynamics::straggler_extra_ns` of its gradient's time, or
/// of `compute_us`), as the process engine's straggler sleeps it.
struct Clock {
    /// Fixed computation per round, ns (`compute_us`).
    fixed: Option<u64>,
    /// Per agent: when its current round started; then, once sent, when
    /// it sent.
    start: Vec<u64>,
    /// Per agent: a straggler's extra time this round, ns.
    extra: Vec<u64>,
    sent: Vec<u64>,
    /// Per agent: when it has decoded everything it received.
    decoded: Vec<u64>,
    /// Per agent: the latest arrival among its neighbours' messages.
    latest: Vec<u64>,
    /// Per agent: its outgoing links (none without `[network]`).
    links: Option<Vec<SenderLinks>>,
    receivers: Vec<Vec<usize>>,
    origin: std::time::Instant,
}

impl Clock {
    fn new(inst: &Instance, index: usize) -> Self {
        let plan = &inst.plan;
        let g = &plan.graph;
        let n = g.len();
        let net = plan.network.as_ref();
        let links = net.map(|net| {
            (0..n)
                .map(|j| net.sender(j, g.neighbors(j), index))
                .collect()
        });
        Self {
            fixed: net.and_then(|n| match n.compute {
                Compute::Fixed(ns) => Some(ns),
                Compute::Measured => None,
            }),
            start: vec![0; n],
            extra: vec![0; n],
            sent: vec![0; n],
            decoded: vec![0; n],
            latest: vec![0; n],
            links,
            receivers: (0..n).map(|i| g.neighbors(i).to_vec()).collect(),
            origin: std::time::Instant::now(),
        }
    }

    /// Real time, ns, to measure computation (unused when it is fixed).
    fn now(&self) -> u64 {
        match self.fixed {
            Some(_) => 0,
            None => self.origin.elapsed().as_nanos() as u64,
        }
    }

    fn took(&self, t0: u64) -> u64 {
        match self.fixed {
            Some(_) => 0,
            None => self.now().saturating_sub(t0),
        }
    }

    /// The computation of agent `j`'s gradient, started at real `t0`, ns
    /// (`compute_us` when that is fixed).
    fn gradient_ns(&self, t0: u64) -> u64 {
        self.fixed.unwrap_or_else(|| self.took(t0))
    }

    /// Agent `j`, a straggler, computes `ns` longer this round.
    fn straggle(&mut self, j: usize, ns: u64) {
        self.extra[j] = ns;
    }

    /// Agent `j` encoded its round-`t` message of `bytes` after starting
    /// its gradient at real time `t0`, for the neighbours whose slot
    /// `to` admits.
    fn sent(&mut self, j: usize, t: u64, t0: u64, bytes: u64, to: impl Fn(usize) -> bool) {
        let s = self.computed(j, t0);
        match &mut self.links {
            Some(links) => {
                let (latest, receivers) = (&mut self.latest, &self.receivers[j]);
                links[j].send(t, s, bytes, to, |k, d| {
                    let i = receivers[k];
                    latest[i] = latest[i].max(d.arrival_ns);
                });
            }
            None => {
                for (k, &i) in self.receivers[j].iter().enumerate() {
                    if to(k) {
                        self.latest[i] = self.latest[i].max(s);
                    }
                }
            }
        }
    }

    /// Agent `j` is done computing its round (gradient and encodes,
    /// started at real `t0`); returns that time.
    fn computed(&mut self, j: usize, t0: u64) -> u64 {
        let compute = self.fixed.unwrap_or_else(|| self.took(t0));
        let s = self.start[j] + compute + self.extra[j];
        self.sent[j] = s;
        s
    }

    /// Agent `i` decoded its neighbours' messages, starting at real `t0`.
    fn decoded(&mut self, i: usize, t0: u64) {
        self.decoded[i] = self.sent[i] + self.took(t0);
    }

    /// Agent `i` stepped, starting at real `t0`: its round ends.
    fn stepped(&mut self, i: usize, t0: u64) {
        let ready = self.decoded[i].max(self.latest[i]);
        self.start[i] = ready + self.took(t0);
        self.latest[i] = 0;
        self.extra[i] = 0;
    }

    /// The end of the round just modelled (the slowest agent), s.
    fn round_end_s(&self) -> f64 {
        self.start.iter().copied().max().unwrap_or(0) as f64 / 1e9
    }
}

/// Totals of a completed experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The last row.
    pub last: TraceRow,
    /// Smallest residual seen.
    pub min_residual: f64,
}

/// Runs experiment `index`, calling `observer` with each logged row,
/// from round 0 (the initial point) to the last. The observer may stop the
/// run; rows already observed stay valid.
pub fn run_experiment(
    inst: &Instance,
    index: usize,
    observer: &mut dyn FnMut(&TraceRow) -> ControlFlow<()>,
) -> Result<Outcome, EngineError> {
    let mut agents = inst.agents(index)?;
    // rows are evaluated on a second thread while the next rounds compute
    std::thread::scope(|scope| {
        let n = agents.len();
        let mut rows = rows::Rows::start(scope, &inst.problem, &inst.optimum, n, observer);
        match rounds(inst, index, &mut agents, &mut rows) {
            Ok(()) => rows.finish().map(|last| Outcome {
                last,
                min_residual: last.min_residual,
            }),
            Err(e) => Err(rows.fail(e)),
        }
    })
}

/// Every agent's messages of the current round: the in-memory exchange.
/// Agent `i`'s shared message, and on a changing graph one per neighbour
/// slot for the edges that get their own.
struct Outboxes {
    shared: Vec<(MessageHeader, Vec<u8>)>,
    edges: Vec<Vec<(MessageHeader, Vec<u8>)>>,
    /// Per agent and slot: that neighbour's slot of this agent.
    back: Vec<Vec<usize>>,
}

impl Outboxes {
    fn new(graph: &Graph, agents: &[Agent], changing: bool) -> Self {
        let buffer = |a: &Agent| (MessageHeader::default(), vec![0u8; a.payload_len()]);
        let n = agents.len();
        Self {
            shared: agents.iter().map(buffer).collect(),
            edges: agents
                .iter()
                .map(|a| match changing {
                    true => (0..a.degree()).map(|_| buffer(a)).collect(),
                    false => Vec::new(),
                })
                .collect(),
            back: (0..n)
                .map(|i| {
                    graph
                        .neighbors(i)
                        .iter()
                        .map(|&j| graph.neighbors(j).partition_point(|&k| k < i))
                        .collect()
                })
                .collect(),
        }
    }

    /// Where agent `i` writes its message for `edge` (`None`: shared).
    fn slot_mut(&mut self, i: usize, edge: Option<usize>) -> &mut (MessageHeader, Vec<u8>) {
        match edge {
            None => &mut self.shared[i],
            Some(s) => &mut self.edges[i][s],
        }
    }

    /// The message agent `i` gets from its neighbour `j` in slot `slot`:
    /// `j`'s shared one, or, where `want` names a recipient, the one `j`
    /// encoded for `i` alone.
    fn message(&self, i: usize, slot: usize, j: usize, want: &Expected) -> (&MessageHeader, &[u8]) {
        let (h, p) = match want.recipient {
            None => &self.shared[j],
            Some(_) => &self.edges[j][self.back[i][slot]],
        };
        (h, &p[..h.payload_len as usize])
    }
}

/// Round 0's row, every round, and the rows of the logged rounds.
fn rounds(
    inst: &Instance,
    index: usize,
    agents: &mut [Agent],
    rows: &mut rows::Rows<'_>,
) -> Result<(), EngineError> {
    let graph = &inst.plan.graph;
    let changing = inst.plan.changing_graph();
    let dynamics = inst.plan.dynamics.as_ref();
    let skips = inst.plan.experiments[index].params.trigger.is_some();
    let mut protocols: Vec<Protocol> = agents
        .iter()
        .map(|a| Protocol::new(a, index, skips, changing.is_some()))
        .collect();
    let mut boxes = Outboxes::new(graph, agents, changing.is_some());
    let mut want = Vec::new();
    let mut trace = TraceBuilder::default();
    let mut round_graph = RoundGraph::new();
    rows.push(0, agents, &trace)?;
    let mut clock = Clock::new(inst, index);
    for t in 0..inst.plan.rounds() {
        if let Some(d) = changing {
            round_graph.derive(graph, d, t);
        }
        let mut ledger = Ledger::default();
        for (i, a) in agents.iter_mut().enumerate() {
            let t0 = clock.now();
            a.enter_round(&round_graph);
            a.compute_gradient();
            if let Some(d) = dynamics {
                // a straggler computes longer: the process engine sleeps
                // this long after its gradient, this one models it
                clock.straggle(i, d.straggler_extra_ns(i, t, clock.gradient_ns(t0)));
            }
            let sent = protocols[i].send(a, t, |out, fill| {
                let (header, buf) = boxes.slot_mut(i, out.edge);
                *header = out.header;
                let filled = fill(&mut buf[..out.header.payload_len as usize]);
                clock.sent(i, t, t0, out.wire_bytes(), |s| out.to.includes(s));
                Ok::<_, std::convert::Infallible>(filled)
            });
            let sent = match sent {
                Ok(sent) => sent?,
                Err(never) => match never {},
            };
            if sent.messages() == 0 {
                clock.computed(i, t0);
            }
            ledger.add(sent);
        }
        for (i, a) in agents.iter_mut().enumerate() {
            let t0 = clock.now();
            protocols[i].expect(a, t, &mut want);
            let receiver = Receiver {
                agent: i,
                experiment: index,
                aborted: &[],
                changing: changing.is_some(),
            };
            for (slot, w) in want.iter().enumerate() {
                let Some(w) = w else { continue };
                let j = graph.neighbors(i)[slot];
                let (header, payload) = boxes.message(i, slot, j, w);
                let protocol = |source| EngineError::Protocol {
                    receiver: i,
                    sender: j,
                    round: t,
                    source,
                };
                match classify(header, payload.len(), w, &receiver) {
                    Verdict::Use if header.is_skip() => {}
                    Verdict::Use => a
                        .absorb(slot, payload)
                        .map_err(|e| protocol(ProtocolError::Decode(e)))?,
                    Verdict::Bad(e) => return Err(protocol(e)),
                    // the in-memory exchange holds this round's messages
                    // alone, and nobody aborts in it
                    Verdict::Stale => {
                        let (expected, got) = (w.round, header.round);
                        return Err(protocol(ProtocolError::Round { expected, got }));
                    }
                    Verdict::Abort => return Err(protocol(ProtocolError::UnexpectedAbort)),
                }
            }
            clock.decoded(i, t0);
        }
        for (i, a) in agents.iter_mut().enumerate() {
            let t0 = clock.now();
            a.finish_round()?;
            clock.stepped(i, t0);
        }
        trace.count(ledger.bits, ledger.wire_bytes);
        trace.messages_skipped += ledger.skipped;
        trace.active_edges = match changing {
            Some(_) => round_graph.edge_count(),
            None => graph.edge_count(),
        } as u64;
        trace.time_s = clock.round_end_s();
        if inst.logs_round(t + 1) {
            rows.push(t + 1, agents, &trace)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::problem::{DEFAULT_PATIENCE, EndReason, MAX_ITERATIONS, newton_cg, start_points};

    fn rows_of(
        inst: &Instance,
        index: usize,
        stop_at: Option<u64>,
    ) -> (Vec<TraceRow>, EngineError) {
        let mut seen = Vec::new();
        let r = run_experiment(inst, index, &mut |row| {
            // time_s is measured computation: keep the convergence columns
            seen.push(TraceRow {
                time_s: 0.0,
                ..*row
            });
            match Some(row.round) == stop_at {
                true => ControlFlow::Break(()),
                false => ControlFlow::Continue(()),
            }
        });
        let end = match r {
            Ok(o) => {
                let last = TraceRow {
                    time_s: 0.0,
                    ..o.last
                };
                assert_eq!(Some(&last), seen.last());
                EngineError::Stopped { round: u64::MAX }
            }
            Err(e) => e,
        };
        (seen, end)
    }

    #[test]
    fn rows_evaluated_beside_the_rounds_are_those_of_an_inline_evaluation_in_order() {
        let mut c = Config::paper();
        c.rounds = 150;
        let inst = Instance::new(Plan::resolve(c).unwrap()).unwrap();
        let (all, _) = rows_of(&inst, 2, None);
        assert_eq!(all.len(), 151);
        // round 0 as an Evaluator on this thread gives it (every later
        // row is pinned by the paper traces' hashes)
        let agents = inst.agents(2).unwrap();
        let mut eval = crate::metrics::Evaluator::new(&inst.problem, &inst.optimum);
        let first = TraceBuilder::default().row(0, eval.evaluate(agents.iter().map(|a| a.x())));
        assert_eq!(
            TraceRow {
                time_s: 0.0,
                ..first
            },
            all[0]
        );
        let (want, _) = rows_of(&inst, 2, None);
        assert_eq!(all, want, "two runs give the same rows");
        for (k, row) in all.iter().enumerate() {
            assert_eq!(row.round, k as u64);
            let min = all[..=k]
                .iter()
                .map(|r| r.residual)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(row.min_residual, min, "round {k}");
        }
        // a stop mid-batch and at a batch's end: exactly the rows up to it
        for stop in [0, 37, 63, 64, 150] {
            let (seen, end) = rows_of(&inst, 2, Some(stop));
            assert_eq!(seen, all[..=stop as usize], "stop at {stop}");
            assert_eq!(end, EngineError::Stopped { round: stop });
        }
    }

    #[test]
    fn a_divergence_comes_after_every_row_before_it() {
        let mut c = Config::paper();
        c.problem.noise_variance = 0.0;
        c.rounds = 500;
        let mut k = 0;
        c.retain_experiments(|_| {
            k += 1;
            k <= 3
        });
        c.experiments[2].eta = Some(crate::config::Param::Number(50.0));
        let inst = Instance::new(Plan::resolve(c).unwrap()).unwrap();
        let (seen, end) = rows_of(&inst, 2, None);
        let EngineError::Diverged(e) = end else {
            panic!("expected divergence, got {end:?}");
        };
        // the round that diverged (0-based) is the one the last row seen
        // came before
        let round = seen.last().unwrap().round;
        assert!(
            e.to_string().contains(&format!("round {round}")),
            "{e} after {round}"
        );
        assert!(seen.iter().enumerate().all(|(k, r)| r.round == k as u64));
        // a stop at that last row still wins over the divergence
        let (stopped, end) = rows_of(&inst, 2, Some(round));
        assert_eq!(stopped, seen);
        assert_eq!(end, EngineError::Stopped { round });
    }

    #[test]
    fn the_paper_optimum_is_the_single_descent_from_the_mean_to_the_bit() {
        let inst = Instance::new(Plan::resolve(Config::paper()).unwrap()).unwrap();
        // x* and f* as the one descent from the mean of x0 finds them
        // with the blocked loss kernels (within 20 ulps of the values
        // with libm's exp and log)
        let want: [u64; 10] = [
            0xbf62735e410dac06,
            0xbf9ce9501c3a4c15,
            0xbfb260db128f20ec,
            0xbfb54ace956727b5,
            0x3f958d9528b10be9,
            0x3f87dadfb7fd4490,
            0x3fc12a65e073e43e,
            0x3fa93f281fbf166a,
            0x3f8cbdd5c9d9b0ec,
            0xbfafeed0cec8d0cc,
        ];
        let bits: Vec<u64> = inst.optimum.x_star.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, want);
        assert_eq!(inst.optimum.f_star.to_bits(), 0x3fe60a22eca2bc6f);
        let mean = start_points(&inst.x0, 1, 1, 1.0).remove(0).x;
        let one = newton_cg(&inst.problem, &mean, 1e-10, MAX_ITERATIONS, &|| false).unwrap();
        assert_eq!(one.x, inst.optimum.x_star);
        let e = &inst.optimum.evidence;
        // one minimum: the default starts, then `patience` more that find
        // nothing lower than the first
        let n = 1 + DEFAULT_PATIENCE;
        assert_eq!((e.starts, e.converged, e.points.len()), (n, n, 1));
        assert_eq!(e.ended.map(|x| x.reason), Some(EndReason::Patience));
        assert!(e.positive_definite());
    }
}
