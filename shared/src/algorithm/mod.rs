//! The algorithms as per-agent state machines.
//!
//! An [`Agent`] holds its own state and, per neighbour slot, whatever it
//! derives from that neighbour's compressed messages. One round `t`:
//!
//! 1. [`Agent::compute_gradient`]: stochastic gradient at `x_t`;
//! 2. [`Agent::encode`]: the outgoing message `C(…)` straight into the
//!    caller's bytes; the agent then decodes its own bytes, so it sees
//!    itself exactly as its neighbours do;
//! 3. [`Agent::absorb`], once per neighbour slot, in any order: decode
//!    that neighbour's round-`t` payload and fold it into the slot's state;
//! 4. [`Agent::finish_round`]: the update to `x_{t+1}`, reducing over
//!    slots in neighbour order.
//!
//! No clock, no I/O, no sleeping: both engines drive exactly this code.
//!
//! A round that does not communicate ([`Agent::communicates`]: LEAD's
//! round 0, SPARQ-SGD between synchronizations) is phases 1 and 4 alone,
//! and its step is `x ← x − η g`. A message of [`Agent::sections`] > 1
//! (BEER, C-GT) is that many codec payloads back to back, compressed in
//! order. A rule whose update is split around the gradient uses the
//! hooks of [`Rule`] (`before_gradient`, `gradient_taken`, an initial
//! gradient at `x_0`); each rule's module doc says how its update maps
//! onto the phases (docs/methods.md).
//!
//! On a graph that changes ([`crate::dynamics`]), [`Agent::enter_round`]
//! comes first with the round's graph: the agent then sends only to the
//! neighbours it has an edge to this round ([`Agent::sends_shared`],
//! [`Agent::edge_targets`]), absorbs only theirs, and steps with that
//! round's weights or Laplacian (see [`edges`] for the per-edge copies of
//! every rule with references). Without [`AgentSetup::changing_graph`] none of
//! this runs and the step is the static one, to the bit.

mod beer;
mod cgt;
mod choco;
mod cpsgd;
mod dsgd;
pub mod edges;
mod iterate;
mod lead;
mod params;
mod pdsgd;
mod primal_dual;
pub mod theory;
mod tracking;

pub use params::{Algorithm, AlgorithmKind, ExperimentSpec, MessageSize, Params, Traffic};

use crate::compress::{CodecId, Compressor, DecodeError, EncodeError, WireFloat};
use crate::dynamics::RoundGraph;
use crate::graph::Graph;
use crate::problem::{LocalProblem, Oracle, OracleKind};
use crate::rng::{self, Purpose, Rng};
use crate::schedule::Schedule;
use edges::{RoundView, Side, Whose};
use std::sync::Arc;
use thiserror::Error;

/// Why an agent could not step.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StepError {
    /// The iterate became NaN or infinite.
    #[error("agent {agent} diverged in round {round}: {what} is not finite")]
    Diverged {
        agent: usize,
        round: u64,
        what: &'static str,
    },
    /// The agent's own message failed to decode (a codec bug).
    #[error("agent {agent} could not decode its own message in round {round}: {source}")]
    OwnMessage {
        agent: usize,
        round: u64,
        source: DecodeError,
    },
    /// The engine asked for a message in a round that sends none
    /// ([`Agent::communicates`] is false): a driver bug, refused rather
    /// than folded into the state.
    #[error("agent {agent} was asked for a message in round {round}, which sends none")]
    Silent { agent: usize, round: u64 },
    /// The caller's buffer has the wrong size.
    #[error("agent {agent}: {source}")]
    Buffer { agent: usize, source: EncodeError },
}

/// Where each algorithm differs: what it sends and how it updates. The
/// hooks that mix take `round`, `Some` on a graph that changes: that
/// round's edges and weights ([`edges::Mixing`] decides which apply).
trait Rule: Send + std::fmt::Debug {
    /// The vector to compress and send at iteration `t` into `out`.
    fn message(&mut self, t: u64, x: &[f64], g: &[f64], out: &mut [f64]);
    /// Fold in a decoded message: the agent's own, sent on a side, or a
    /// neighbour's; both ends fold it in alike.
    fn absorb(&mut self, t: u64, whose: Whose, q: &[f64]);
    /// `x_t → x_{t+1}`; returns the name of a non-finite state, if any.
    fn step(&mut self, s: Step<'_>) -> Option<&'static str>;

    /// Whether it takes one gradient at `x_0` before round 0.
    fn needs_initial_gradient(&self) -> bool {
        false
    }
    /// That gradient.
    fn initial_gradient(&mut self, _g: &[f64]) {}
    /// Round `t`, before its gradient: the part of the update the gradient
    /// is taken after (BEER moves `x` here).
    fn before_gradient(&mut self, _t: u64, _x: &mut [f64], _round: Option<&RoundView>) {}
    /// Round `t`'s gradient `g` (at the `x` it holds now) is taken.
    fn gradient_taken(&mut self, _t: u64, _g: &[f64], _round: Option<&RoundView>) {}

    /// Whether its messages are increments against references both ends
    /// track ([`edges::OwnCopies`]): then an edge that misses a round keeps
    /// its own copies ([`edges`]).
    fn per_edge(&self) -> bool {
        false
    }
    /// Edge `slot` misses its first round: its own copies of the agent's
    /// references start as the shared ones, before this round's update.
    fn split(&mut self, _slot: usize) {}
    /// The vector to compress for split edge `slot`, after
    /// [`Rule::message`] of the same round.
    fn edge_message(&mut self, _t: u64, _slot: usize, _x: &[f64], _out: &mut [f64]) {}
}

/// Round `t`'s update as a rule makes it: the iterate `x_t` to move to
/// `x_{t+1}`, the round's gradient `g`, and `round`, `Some` on a graph
/// that changes.
struct Step<'a> {
    t: u64,
    x: &'a mut [f64],
    g: &'a [f64],
    round: Option<&'a RoundView<'a>>,
}

/// One agent of one experiment.
#[derive(Debug)]
pub struct Agent {
    id: usize,
    rule: Box<dyn Rule>,
    /// Which rounds communicate, and how many sections a message has.
    algorithm: Algorithm,
    size: MessageSize,
    compressor: Box<dyn Compressor>,
    compressor_rng: Rng,
    oracle: Oracle,
    local: Arc<LocalProblem>,
    x: Vec<f64>,
    g: Vec<f64>,
    work: Vec<f64>,
    q: Vec<f64>,
    t: u64,
    /// Sorted neighbours of the base graph.
    neighbors: Vec<usize>,
    /// `Some` on a graph that changes.
    round: Option<edges::RoundState>,
    /// The experiment's event trigger `c_k`.
    trigger: Option<Schedule>,
    /// Which message `work` holds, once [`Agent::suppresses`] or
    /// [`Agent::suppresses_edge`] has computed it for the encode to come.
    work_for: Option<WorkFor>,
}

/// The message `Agent::work` was computed for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WorkFor {
    Shared,
    Edge(usize),
}

/// Inputs to build one agent.
#[derive(Debug)]
pub struct AgentSetup<'a> {
    /// Agent index.
    pub id: usize,
    /// The graph.
    pub graph: &'a Graph,
    /// The experiment.
    pub spec: &'a ExperimentSpec,
    /// The agent's objective.
    pub local: Arc<LocalProblem>,
    /// Initial iterate.
    pub x0: &'a [f64],
    /// Gradient oracle.
    pub oracle: OracleKind,
    /// Run seed.
    pub seed: u64,
    /// Float width on the wire.
    pub wire: WireFloat,
    /// The graph changes from round to round ([`crate::dynamics`]): the
    /// engine calls [`Agent::enter_round`] every round.
    pub changing_graph: bool,
}

fn vecs(count: usize, d: usize) -> Vec<Vec<f64>> {
    vec![vec![0.0; d]; count]
}

/// The registry's other half (the config's is `config/algorithms.rs`):
/// each algorithm's rule from its parameters.
fn build_rule(s: &AgentSetup<'_>, d: usize) -> Box<dyn Rule> {
    let nb = s.graph.neighbors(s.id);
    let weights = || -> Vec<f64> {
        nb.iter()
            .map(|&j| s.graph.metropolis_weight(s.id, j))
            .collect()
    };
    let at = edges::Shape {
        d,
        degree: nb.len(),
        changing: s.changing_graph,
    };
    match s.spec.params.algorithm {
        Algorithm::CpSgd {
            eta,
            gamma,
            omega,
            alpha_x,
        } => {
            let p = primal_dual::Gains { eta, gamma, omega };
            Box::new(cpsgd::CpSgd::new(at, p, alpha_x))
        }
        Algorithm::PdSgd { eta, gamma, omega } => {
            let p = primal_dual::Gains { eta, gamma, omega };
            let step = primal_dual::PrimalDual::new(d, p);
            Box::new(iterate::SendsIterate::new(at, step))
        }
        Algorithm::Dsgd { eta } => {
            let w_self = s.graph.metropolis_self_weight(s.id);
            let step = dsgd::Dsgd::new(weights(), w_self, eta);
            Box::new(iterate::SendsIterate::new(at, step))
        }
        // SPARQ-SGD's rounds without messages are the agent's
        Algorithm::ChocoSgd { eta, gamma } | Algorithm::SparqSgd { eta, gamma, .. } => {
            Box::new(choco::Choco::new(at, weights(), eta, gamma))
        }
        Algorithm::Lead { eta, gamma, alpha } => {
            Box::new(lead::Lead::new(at, weights(), eta, gamma, alpha))
        }
        Algorithm::Beer { eta, gamma } => Box::new(beer::Beer::new(at, weights(), eta, gamma)),
        Algorithm::CGt {
            eta,
            gamma_x,
            gamma_y,
            alpha_x,
            alpha_y,
        } => Box::new(cgt::CGt::new(
            at,
            weights(),
            cgt::Gains {
                eta,
                gamma_x,
                gamma_y,
                alpha_x,
                alpha_y,
            },
        )),
    }
}

/// Why an agent (or its message size) could not be set up for its
/// experiment. The config validates both, so this is a breach of its
/// checks or an agent handed another agent's input.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SetupError {
    /// The compressor cannot be built at this dimension (its own word).
    #[error("{0}")]
    Compressor(String),
    /// The initial point has another dimension than the problem.
    #[error("x0 has dimension {got}, expected {expected}")]
    InitialPoint {
        /// The initial point's length.
        got: usize,
        /// The problem's dimension.
        expected: usize,
    },
}

impl Agent {
    /// Builds the agent; the config has validated the spec.
    pub fn new(s: AgentSetup<'_>) -> Result<Self, SetupError> {
        let d = s.local.dim;
        let compressor = s
            .spec
            .compressor
            .build(d, s.wire)
            .map_err(SetupError::Compressor)?;
        let rule = build_rule(&s, d);
        if s.x0.len() != d {
            return Err(SetupError::InitialPoint {
                got: s.x0.len(),
                expected: d,
            });
        }
        let round = s
            .changing_graph
            .then(|| edges::RoundState::new(s.graph.neighbors(s.id), rule.per_edge()));
        let algorithm = s.spec.params.algorithm;
        let size = MessageSize::of(algorithm.sections(), &*compressor);
        let len = algorithm.sections() * d;
        Ok(Self {
            id: s.id,
            rule,
            algorithm,
            size,
            compressor,
            compressor_rng: rng::stream(s.seed, s.id as u64, Purpose::Compressor),
            oracle: Oracle::new(s.oracle, s.local.samples(), s.seed, s.id),
            local: s.local,
            x: s.x0.to_vec(),
            g: vec![0.0; d],
            work: vec![0.0; len],
            q: vec![0.0; len],
            t: 0,
            neighbors: s.graph.neighbors(s.id).to_vec(),
            round,
            trigger: s.spec.params.trigger,
            work_for: None,
        })
    }

    /// Agent index.
    pub fn id(&self) -> usize {
        self.id
    }

    /// Neighbour `slot` (of the base graph).
    pub fn neighbor(&self, slot: usize) -> usize {
        self.neighbors[slot]
    }

    /// The round the agent is in: it holds `x_t`.
    pub fn round(&self) -> u64 {
        self.t
    }

    /// Current iterate `x_t`.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Neighbours of the base graph (slots).
    pub fn degree(&self) -> usize {
        self.neighbors.len()
    }

    /// Vectors per message: [`Agent::sections`] codec payloads back to
    /// back, each of the codec's own length, compressed in order.
    pub fn sections(&self) -> usize {
        self.algorithm.sections()
    }

    /// Whether the current round exchanges messages at all. In a round
    /// that does not, the engines call [`Agent::compute_gradient`] and
    /// [`Agent::finish_round`] only: nothing is sent, nothing counted.
    pub fn communicates(&self) -> bool {
        self.algorithm.communicates(self.t)
    }

    /// Exact payload length of every message (all its sections).
    pub fn payload_len(&self) -> usize {
        self.size.payload_bytes
    }

    /// The paper's bits per message (all its sections).
    pub fn nominal_bits(&self) -> u64 {
        self.size.nominal_bits
    }

    /// Codec id of the messages.
    pub fn codec(&self) -> CodecId {
        self.compressor.id()
    }

    /// Float width of the messages.
    pub fn wire_float(&self) -> WireFloat {
        self.compressor.wire_float()
    }

    /// Phase 1: the stochastic gradient at `x_t`.
    pub fn compute_gradient(&mut self) {
        if self.t == 0 && self.rule.needs_initial_gradient() {
            self.oracle.sample(&self.local, &self.x, &mut self.g);
            self.rule.initial_gradient(&self.g);
        }
        let round = self.round.as_ref().map(edges::RoundState::view);
        self.rule
            .before_gradient(self.t, &mut self.x, round.as_ref());
        self.oracle.sample(&self.local, &self.x, &mut self.g);
        self.rule.gradient_taken(self.t, &self.g, round.as_ref());
    }

    /// Phase 0 on a graph that changes: round `t`'s graph. The edges that
    /// are down this round are neither sent to nor absorbed from; an edge
    /// of a rule with references (`Rule::per_edge`) that misses its
    /// first round splits off. A round that does not communicate misses
    /// nothing: no edge is up and none splits. Without
    /// [`AgentSetup::changing_graph`] it does nothing.
    pub fn enter_round(&mut self, graph: &RoundGraph) {
        let talks = self.communicates();
        if let Some(r) = &mut self.round {
            r.enter(self.id, graph, talks, &mut *self.rule);
        }
    }

    /// Whether this round sends the one shared message (encoded by
    /// [`Agent::encode`]): always on a fixed graph; on a changing one when
    /// an edge that uses it is up.
    pub fn sends_shared(&self) -> bool {
        self.round.as_ref().is_none_or(|r| r.sends_shared())
    }

    /// Whether this round's message from neighbour `slot` is its shared
    /// one (else one it encoded for this agent alone).
    pub fn receives_shared(&self, slot: usize) -> bool {
        self.round.as_ref().is_none_or(|r| !r.split(slot))
    }

    /// Whether the edge to neighbour `slot` is up this round (always on a
    /// fixed graph).
    pub fn edge_up(&self, slot: usize) -> bool {
        self.round.as_ref().is_none_or(|r| r.up(slot))
    }

    /// The slots this round sends a message of their own to (split edges
    /// that are up), in slot order; empty on a fixed graph.
    pub fn edge_targets(&self) -> &[usize] {
        self.round.as_ref().map_or(&[], |r| r.edge_targets())
    }

    /// Phase 2, before encoding: computes this round's shared message and
    /// says whether the event trigger suppresses it (its squared norm is
    /// at most `c_k`, `c_k > 0`). A suppressed message is not encoded:
    /// the caller sends its header alone, flagged "no update"
    /// (`wire::FLAG_SKIP`), and neither this agent's copy of itself nor
    /// its neighbours' copy of it moves. Without a trigger it is never
    /// suppressed.
    pub fn suppresses(&mut self) -> bool {
        self.prepare_message();
        self.work_for = Some(WorkFor::Shared);
        self.triggered()
    }

    /// [`Agent::suppresses`] for split edge `slot`'s own message.
    pub fn suppresses_edge(&mut self, slot: usize) -> bool {
        self.prepare_message();
        self.rule
            .edge_message(self.t, slot, &self.x, &mut self.work);
        self.work_for = Some(WorkFor::Edge(slot));
        self.triggered()
    }

    /// Whether `work` is small enough for the trigger to skip it. A scale
    /// of 0 never skips, not even a zero difference: such a trigger is the
    /// same run as none, to the bit.
    fn triggered(&self) -> bool {
        let Some(c) = self.trigger.map(|s| s.at(self.t)) else {
            return false;
        };
        c > 0.0 && self.work.iter().map(|v| v * v).sum::<f64>() <= c
    }

    /// Phase 2: writes this round's payload into `out` (exactly
    /// [`Agent::payload_len`] bytes), then absorbs it itself.
    pub fn encode(&mut self, out: &mut [u8]) -> Result<(), StepError> {
        if self.work_for.take() != Some(WorkFor::Shared) {
            self.prepare_message();
        }
        self.encode_work(out)?;
        self.rule.absorb(self.t, Whose::Own(Side::Shared), &self.q);
        Ok(())
    }

    /// Phase 2 for split edge `slot` (one of [`Agent::edge_targets`]),
    /// after [`Agent::encode`] if [`Agent::sends_shared`]: the message of
    /// that neighbour alone, against the edge's own reference.
    pub fn encode_edge(&mut self, slot: usize, out: &mut [u8]) -> Result<(), StepError> {
        if self.work_for.take() != Some(WorkFor::Edge(slot)) {
            self.prepare_message();
            self.rule
                .edge_message(self.t, slot, &self.x, &mut self.work);
        }
        self.encode_work(out)?;
        self.rule
            .absorb(self.t, Whose::Own(Side::Edge(slot)), &self.q);
        Ok(())
    }

    /// [`Rule::message`], once per round (a changing graph may send no
    /// shared message, yet Choco's edge messages need its half step).
    fn prepare_message(&mut self) {
        match &mut self.round {
            None => self.rule.message(self.t, &self.x, &self.g, &mut self.work),
            Some(r) if !r.prepared => {
                r.prepared = true;
                self.rule.message(self.t, &self.x, &self.g, &mut self.work);
            }
            Some(_) => {}
        }
    }

    /// Compresses `work` into `out`, section by section, then decodes
    /// `out` into `q`.
    fn encode_work(&mut self, out: &mut [u8]) -> Result<(), StepError> {
        let (agent, round) = (self.id, self.t);
        if !self.communicates() {
            return Err(StepError::Silent { agent, round });
        }
        if out.len() != self.payload_len() {
            let (expected, got) = (self.payload_len(), out.len());
            let source = EncodeError::Buffer { expected, got };
            return Err(StepError::Buffer { agent, source });
        }
        let (d, len) = (self.x.len(), self.compressor.payload_len());
        for (work, bytes) in self.work.chunks_exact(d).zip(out.chunks_exact_mut(len)) {
            self.compressor
                .encode(work, &mut self.compressor_rng, bytes)
                .map_err(|e| match e {
                    EncodeError::NonFinite { .. } => StepError::Diverged {
                        agent,
                        round,
                        what: "the outgoing message",
                    },
                    e @ EncodeError::Buffer { .. } => StepError::Buffer { agent, source: e },
                })?;
        }
        self.decode_into_q(out)
            .map_err(|source| StepError::OwnMessage {
                agent,
                round,
                source,
            })
    }

    /// Decodes every section of `payload` into `q`; on error `q` is not
    /// to be used.
    fn decode_into_q(&mut self, payload: &[u8]) -> Result<(), DecodeError> {
        if payload.len() != self.payload_len() {
            return Err(DecodeError::Length {
                expected: self.payload_len(),
                got: payload.len(),
            });
        }
        let (d, len) = (self.x.len(), self.compressor.payload_len());
        for (q, bytes) in self.q.chunks_exact_mut(d).zip(payload.chunks_exact(len)) {
            self.compressor.decode(bytes, q)?;
        }
        Ok(())
    }

    /// Phase 3: decodes neighbour `slot`'s round-`t` payload and folds it
    /// in. On error nothing of the payload is used. A message flagged "no
    /// update" has no payload and is not absorbed: the copy of that
    /// neighbour stays as it is, as the sender's own copy does.
    pub fn absorb(&mut self, slot: usize, payload: &[u8]) -> Result<(), DecodeError> {
        self.decode_into_q(payload)?;
        self.rule.absorb(self.t, Whose::Neighbour(slot), &self.q);
        Ok(())
    }

    /// Phase 4: the update to `x_{t+1}`.
    pub fn finish_round(&mut self) -> Result<(), StepError> {
        self.work_for = None;
        let bad = if !self.communicates() {
            local_step(self.algorithm.eta().at(self.t), &mut self.x, &self.g);
            None
        } else {
            if self.round.is_some() {
                // an agent that sent nothing still needs the round's
                // message (Choco-SGD's half step)
                self.prepare_message();
            }
            let round = self.round.as_mut().map(|r| {
                r.prepared = false;
                r.view()
            });
            self.rule.step(Step {
                t: self.t,
                x: &mut self.x,
                g: &self.g,
                round: round.as_ref(),
            })
        };
        if let Some(what) = bad {
            return Err(StepError::Diverged {
                agent: self.id,
                round: self.t + 1,
                what,
            });
        }
        if self.x.iter().any(|v| !v.is_finite()) {
            return Err(StepError::Diverged {
                agent: self.id,
                round: self.t + 1,
                what: "the iterate",
            });
        }
        self.t += 1;
        Ok(())
    }
}

/// A round without messages: `x ← x − η g`.
#[inline]
fn local_step(eta: f64, x: &mut [f64], g: &[f64]) {
    for (xs, gs) in x.iter_mut().zip(g) {
        *xs -= eta * gs;
    }
}

/// `out = a - b` elementwise.
#[inline]
fn sub(out: &mut [f64], a: &[f64], b: &[f64]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x - y;
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `h += q`, coordinate by coordinate.
#[inline]
fn add(h: &mut [f64], q: &[f64]) {
    for (a, b) in h.iter_mut().zip(q) {
        *a += b;
    }
}

#[cfg(test)]
mod method_tests;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod trigger_tests;
