//! Trace rows evaluated on a second thread while the next rounds compute.
//!
//! The engine copies the iterates of a logged round into the
//! [`EvalWorker`] and goes on; this side builds the rows from what comes
//! back and calls the observer with them, so the observer sees the same
//! rows in the same order as if they were computed inline, only a few
//! rounds later.

use super::EngineError;
use crate::algorithm::Agent;
use crate::metrics::worker::EvalWorker;
use crate::metrics::{TraceBuilder, TraceRow};
use crate::problem::{Optimum, Problem};
use std::ops::ControlFlow;
use std::thread::Scope;

/// Batches at the worker at once: a few, so the rows trail the rounds by
/// little.
const IN_FLIGHT: usize = 4;

/// One logged round's counters, taken when it was pushed.
#[derive(Debug, Clone, Copy)]
struct Counters {
    round: u64,
    bits: u64,
    wire_bytes: u64,
    time_s: f64,
    active_edges: u64,
    messages_skipped: u64,
}

/// The engine's side of the pipeline.
pub(super) struct Rows<'o> {
    observer: &'o mut dyn FnMut(&TraceRow) -> ControlFlow<()>,
    worker: EvalWorker<Counters>,
    trace: TraceBuilder,
    last: Option<TraceRow>,
    /// The round whose row the observer stopped at.
    stopped: Option<u64>,
}

impl<'o> Rows<'o> {
    /// Starts the worker in `scope` for `agents` iterates of dimension
    /// `problem.dim()`.
    pub(super) fn start<'scope, 'env: 'scope>(
        scope: &'scope Scope<'scope, 'env>,
        problem: &'env Problem,
        optimum: &'env Optimum,
        agents: usize,
        observer: &'o mut dyn FnMut(&TraceRow) -> ControlFlow<()>,
    ) -> Self {
        Self {
            observer,
            worker: EvalWorker::start(scope, (problem, optimum), agents, IN_FLIGHT),
            trace: TraceBuilder::default(),
            last: None,
            stopped: None,
        }
    }

    /// Queues round `round`'s row: the agents' iterates now and the
    /// traffic and time of `trace`. Fails once the observer stopped.
    pub(super) fn push(
        &mut self,
        round: u64,
        agents: &[Agent],
        trace: &TraceBuilder,
    ) -> Result<(), EngineError> {
        if self.stopped.is_none() {
            let c = Counters {
                round,
                bits: trace.bits,
                wire_bytes: trace.wire_bytes,
                time_s: trace.time_s,
                active_edges: trace.active_edges,
                messages_skipped: trace.messages_skipped,
            };
            self.worker.push(c, agents.iter().map(Agent::x));
            self.observe(false);
        }
        self.stopped
            .map_or(Ok(()), |round| Err(EngineError::Stopped { round }))
    }

    /// The last row after every queued row was observed, or the round the
    /// observer stopped at.
    pub(super) fn finish(mut self) -> Result<TraceRow, EngineError> {
        self.observe(true);
        match (self.stopped, self.last) {
            (Some(round), _) => Err(EngineError::Stopped { round }),
            (None, Some(last)) => Ok(last),
            (None, None) => unreachable!("round 0 is always queued"),
        }
    }

    /// `error` after every queued row was observed, unless the observer
    /// stopped at one of them first: the order of events an inline
    /// evaluation would have had.
    pub(super) fn fail(mut self, error: EngineError) -> EngineError {
        self.observe(true);
        match self.stopped {
            Some(round) => EngineError::Stopped { round },
            None => error,
        }
    }

    /// Observes the evaluated rows; with `all`, every queued one.
    fn observe(&mut self, all: bool) {
        let Self {
            observer,
            worker,
            trace,
            last,
            stopped,
        } = self;
        worker.take(all, &mut |c, s| {
            if stopped.is_some() {
                return;
            }
            trace.bits = c.bits;
            trace.wire_bytes = c.wire_bytes;
            trace.time_s = c.time_s;
            trace.active_edges = c.active_edges;
            trace.messages_skipped = c.messages_skipped;
            let row = trace.row(c.round, s);
            *last = Some(row);
            if observer(&row).is_break() {
                *stopped = Some(c.round);
            }
        });
    }
}
