//! Trace rows evaluated on a second thread while the next rounds compute.
//!
//! A row's figures need `f` and `∇f` at `x̄` over every sample: as much work
//! as all agents' gradients together. The engine copies the iterates of a
//! logged round into a batch and goes on; a worker evaluates batches in
//! round order and the engine's thread builds the rows and calls the
//! observer with them, so the observer sees the same rows in the same
//! order as if they were computed inline, only a few rounds later. Rows
//! are handed over in batches so that a wake-up of the worker is paid once
//! per batch, not per round.

use super::EngineError;
use crate::algorithm::Agent;
use crate::metrics::{Evaluator, Snapshot, TraceBuilder, TraceRow};
use crate::problem::{Optimum, Problem};
use std::ops::ControlFlow;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::thread::Scope;

/// Logged rounds per hand-over to the worker.
const BATCH: usize = 32;

/// Batches in flight at once: bounds the memory a slow worker holds.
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

/// Iterates of `counters.len()` logged rounds, `n · d` values each, in
/// agent order.
struct Batch {
    counters: Vec<Counters>,
    xs: Vec<f64>,
}

/// A batch evaluated: its counters, figures, and its buffer for reuse.
struct Done {
    batch: Batch,
    snapshots: Vec<Snapshot>,
}

/// The engine's side of the pipeline.
pub(super) struct Rows<'o> {
    observer: &'o mut dyn FnMut(&TraceRow) -> ControlFlow<()>,
    to_worker: Option<SyncSender<Batch>>,
    from_worker: Receiver<Done>,
    filling: Batch,
    spare: Vec<Batch>,
    in_flight: usize,
    trace: TraceBuilder,
    last: Option<TraceRow>,
    /// The round whose row the observer stopped at.
    stopped: Option<u64>,
    agents: usize,
    dim: usize,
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
        let (to_worker, jobs) = sync_channel::<Batch>(IN_FLIGHT);
        let (done, from_worker) = sync_channel::<Done>(IN_FLIGHT);
        let dim = problem.dim();
        scope.spawn(move || {
            let mut eval = Evaluator::new(problem, optimum);
            for batch in jobs {
                let snapshots = batch
                    .xs
                    .chunks_exact(agents * dim)
                    .map(|round| eval.evaluate(round.chunks_exact(dim)))
                    .collect();
                if done.send(Done { batch, snapshots }).is_err() {
                    break; // the engine stopped listening
                }
            }
        });
        Self {
            observer,
            to_worker: Some(to_worker),
            from_worker,
            filling: Self::empty(agents, dim),
            spare: Vec::new(),
            in_flight: 0,
            trace: TraceBuilder::default(),
            last: None,
            stopped: None,
            agents,
            dim,
        }
    }

    fn empty(agents: usize, dim: usize) -> Batch {
        Batch {
            counters: Vec::with_capacity(BATCH),
            xs: Vec::with_capacity(BATCH * agents * dim),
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
        self.filling.counters.push(Counters {
            round,
            bits: trace.bits,
            wire_bytes: trace.wire_bytes,
            time_s: trace.time_s,
            active_edges: trace.active_edges,
            messages_skipped: trace.messages_skipped,
        });
        for a in agents {
            self.filling.xs.extend_from_slice(a.x());
        }
        if self.filling.counters.len() == BATCH {
            self.send();
        }
        self.observe(false);
        self.stopped
            .map_or(Ok(()), |round| Err(EngineError::Stopped { round }))
    }

    /// The last row after every queued row was observed, or the round the
    /// observer stopped at.
    pub(super) fn finish(mut self) -> Result<TraceRow, EngineError> {
        self.drain();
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
        self.drain();
        match self.stopped {
            Some(round) => EngineError::Stopped { round },
            None => error,
        }
    }

    fn drain(&mut self) {
        if !self.filling.counters.is_empty() {
            self.send();
        }
        self.to_worker = None; // the worker ends after the last batch
        self.observe(true);
    }

    fn send(&mut self) {
        // a bounded number of batches in flight: wait for one back first
        while self.in_flight >= IN_FLIGHT {
            self.receive(true);
        }
        let next = self
            .spare
            .pop()
            .unwrap_or_else(|| Self::empty(self.agents, self.dim));
        let batch = std::mem::replace(&mut self.filling, next);
        if self.stopped.is_some() {
            self.recycle(batch);
            return;
        }
        let sent = self.to_worker.as_ref().map(|tx| tx.send(batch));
        assert!(matches!(sent, Some(Ok(()))), "the row worker ended early");
        self.in_flight += 1;
    }

    /// Observes every evaluated batch; with `all`, waits for all in flight.
    fn observe(&mut self, all: bool) {
        while self.in_flight > 0 && self.receive(all) {}
    }

    /// Takes one evaluated batch and observes its rows; `wait` blocks for
    /// it. Whether one was taken.
    fn receive(&mut self, wait: bool) -> bool {
        let done = match wait {
            true => self.from_worker.recv().ok(),
            false => match self.from_worker.try_recv() {
                Ok(d) => Some(d),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => None,
            },
        };
        let Some(Done { batch, snapshots }) = done else {
            assert!(
                !wait,
                "the row worker ended with {} batches in flight",
                self.in_flight
            );
            return false;
        };
        self.in_flight -= 1;
        for (c, s) in batch.counters.iter().zip(snapshots) {
            if self.stopped.is_some() {
                break;
            }
            self.trace.bits = c.bits;
            self.trace.wire_bytes = c.wire_bytes;
            self.trace.time_s = c.time_s;
            self.trace.active_edges = c.active_edges;
            self.trace.messages_skipped = c.messages_skipped;
            let row = self.trace.row(c.round, s);
            self.last = Some(row);
            if (self.observer)(&row).is_break() {
                self.stopped = Some(c.round);
            }
        }
        self.recycle(batch);
        true
    }

    fn recycle(&mut self, mut batch: Batch) {
        batch.counters.clear();
        batch.xs.clear();
        self.spare.push(batch);
    }
}
