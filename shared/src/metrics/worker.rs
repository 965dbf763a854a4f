//! Snapshots evaluated on a worker thread, handed back in the order their
//! iterates were queued.
//!
//! A snapshot needs `f` and `∇f` at `x̄` over every sample: as much work as
//! all agents' gradients of a round together. The caller queues a logged
//! round's iterates with a tag (whatever else it needs to build the row)
//! and goes on. The worker evaluates them in batches, so its wake-up is
//! paid once per batch, not per round; at most a given number of batches
//! are at the worker at once, which bounds what a slow worker holds.

use super::{Evaluator, Snapshot};
use crate::problem::{Optimum, Problem};
use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::Scope;

/// Queued rounds per hand-over to the worker, at most.
const BATCH: usize = 32;

/// Iterates per hand-over, bytes, at most (unless one round is more): a
/// batch of wide iterates is a few rounds, not [`BATCH`].
const BATCH_BYTES: usize = 256 << 10;

/// Rounds per batch for rounds of `values` f64 each.
fn batch_rounds(values: usize) -> usize {
    (BATCH_BYTES / (8 * values).max(1)).clamp(1, BATCH)
}

/// Iterates of `tags.len()` rounds, `width` values each.
struct Batch<T> {
    tags: Vec<T>,
    xs: Vec<f64>,
}

/// A batch evaluated: one snapshot per tag.
struct Done<T> {
    batch: Batch<T>,
    snapshots: Vec<Snapshot>,
}

/// The caller's side of the worker.
pub struct EvalWorker<T> {
    to_worker: SyncSender<Batch<T>>,
    from_worker: Receiver<Done<T>>,
    filling: Batch<T>,
    spare: Vec<Batch<T>>,
    /// Batches the worker holds.
    at_worker: usize,
    /// At most this many.
    in_flight: usize,
    /// Batches evaluated but not yet taken.
    ready: VecDeque<Done<T>>,
    /// Values per round: agents × dimension.
    width: usize,
    /// Rounds per batch.
    rounds: usize,
}

impl<T> std::fmt::Debug for EvalWorker<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EvalWorker")
            .field("queued", &self.filling.tags.len())
            .field("at_worker", &self.at_worker)
            .field("ready", &self.ready.len())
            .finish()
    }
}

impl<T: Send> EvalWorker<T> {
    /// Starts the worker in `scope` for rounds of `agents` iterates of
    /// dimension `problem.dim()`, holding at most `in_flight` batches (at
    /// least 1) of [`batch_rounds`] rounds. It ends when this side is
    /// dropped (with its sender).
    pub fn start<'scope, 'env: 'scope>(
        scope: &'scope Scope<'scope, 'env>,
        (problem, optimum): (&'env Problem, &'env Optimum),
        agents: usize,
        in_flight: usize,
    ) -> Self
    where
        T: 'scope,
    {
        let in_flight = in_flight.max(1);
        let (to_worker, jobs) = sync_channel::<Batch<T>>(in_flight);
        let (done, from_worker) = sync_channel::<Done<T>>(in_flight);
        let dim = problem.dim();
        let width = agents * dim;
        scope.spawn(move || {
            let mut eval = Evaluator::new(problem, optimum);
            for batch in jobs {
                let snapshots = batch
                    .xs
                    .chunks_exact(width.max(1))
                    .take(batch.tags.len())
                    .map(|round| eval.evaluate(round.chunks_exact(dim.max(1))))
                    .collect();
                if done.send(Done { batch, snapshots }).is_err() {
                    break; // the caller stopped listening
                }
            }
        });
        Self {
            to_worker,
            from_worker,
            filling: Self::empty(batch_rounds(width), width),
            rounds: batch_rounds(width),
            spare: Vec::new(),
            at_worker: 0,
            in_flight,
            ready: VecDeque::new(),
            width,
        }
    }

    fn empty(rounds: usize, width: usize) -> Batch<T> {
        Batch {
            tags: Vec::with_capacity(rounds),
            xs: Vec::with_capacity(rounds * width),
        }
    }

    /// Queues one round: `tag` and its agents' iterates in agent order
    /// (`agents · dim` values in all). A full batch goes to the worker; if
    /// the worker already holds as many as it may, this waits for one back
    /// and keeps it for [`EvalWorker::take`].
    pub fn push<'x>(&mut self, tag: T, iterates: impl IntoIterator<Item = &'x [f64]>) {
        let before = self.filling.xs.len();
        for x in iterates {
            self.filling.xs.extend_from_slice(x);
        }
        assert_eq!(
            self.filling.xs.len() - before,
            self.width,
            "a round's iterates are agents × dimension values"
        );
        self.filling.tags.push(tag);
        if self.filling.tags.len() >= self.rounds {
            self.flush();
        }
    }

    /// Hands the rounds queued so far to the worker, even if fewer than a
    /// batch.
    pub fn flush(&mut self) {
        if self.filling.tags.is_empty() {
            return;
        }
        while self.at_worker >= self.in_flight {
            self.receive(true);
        }
        let next = self
            .spare
            .pop()
            .unwrap_or_else(|| Self::empty(self.rounds, self.width));
        let batch = std::mem::replace(&mut self.filling, next);
        let sent = self.to_worker.send(batch);
        assert!(sent.is_ok(), "the evaluation worker ended early");
        self.at_worker += 1;
    }

    /// Calls `f` with each evaluated round's tag and snapshot, in the order
    /// they were queued. With `all`, first hands over what is queued and
    /// waits for every round; without, takes only what is evaluated.
    pub fn take(&mut self, all: bool, f: &mut dyn FnMut(T, Snapshot)) {
        if all {
            self.flush();
            while self.at_worker > 0 {
                self.receive(true);
            }
        } else {
            while self.at_worker > 0 && self.receive(false) {}
        }
        while let Some(Done {
            mut batch,
            snapshots,
        }) = self.ready.pop_front()
        {
            for (tag, s) in batch.tags.drain(..).zip(snapshots) {
                f(tag, s);
            }
            batch.xs.clear();
            self.spare.push(batch);
        }
    }

    /// Moves one evaluated batch to `ready`; `wait` blocks for it. Whether
    /// one was moved.
    fn receive(&mut self, wait: bool) -> bool {
        let done = match wait {
            true => self.from_worker.recv().ok(),
            false => self.from_worker.try_recv().ok(),
        };
        match done {
            Some(d) => {
                self.at_worker -= 1;
                self.ready.push_back(d);
                true
            }
            None => {
                assert!(
                    !wait,
                    "the evaluation worker ended with {} batches",
                    self.at_worker
                );
                false
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Plan};
    use crate::engine::Instance;

    /// Snapshots come back in push order, equal to inline evaluation,
    /// across batch boundaries and partial flushes.
    #[test]
    fn gives_back_inline_snapshots_in_order() {
        let inst = Instance::new(Plan::resolve(Config::paper()).unwrap()).unwrap();
        let (n, d) = (inst.plan.agents(), inst.problem.dim());
        let rounds: Vec<Vec<f64>> = (0..3 * BATCH + 5)
            .map(|r| {
                (0..n * d)
                    .map(|k| ((r * 7 + k) % 11) as f64 * 0.1 - 0.5)
                    .collect()
            })
            .collect();
        let mut inline = Evaluator::new(&inst.problem, &inst.optimum);
        let want: Vec<Snapshot> = rounds
            .iter()
            .map(|xs| inline.evaluate(xs.chunks_exact(d)))
            .collect();
        let mut got = Vec::new();
        std::thread::scope(|s| {
            let mut w = EvalWorker::start(s, (&inst.problem, &inst.optimum), n, 2);
            for (r, xs) in rounds.iter().enumerate() {
                w.push(r, xs.chunks_exact(d));
                if r % 5 == 0 {
                    w.flush();
                }
                w.take(false, &mut |tag, snap| got.push((tag, snap)));
            }
            w.take(true, &mut |tag, snap| got.push((tag, snap)));
        });
        assert_eq!(got.len(), rounds.len());
        for (r, (tag, snap)) in got.into_iter().enumerate() {
            assert_eq!(tag, r);
            assert_eq!(snap, want[r], "round {r}");
        }
    }
}
