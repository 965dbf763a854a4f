//! Rebuilding each experiment's trace from the agents' telemetry: a row is
//! written once every agent has reported its iterate for that round, with
//! the same evaluator and the same row format as the in-process engine.

use crate::output::TraceWriter;
use anyhow::Result;
use node::protocol::TELEMETRY_BUFFER;
use shared::engine::Instance;
use shared::metrics::{Evaluator, Progress, TraceBuilder};
use shared::telemetry::{self, AgentStats, Head, Status};
use std::collections::BTreeMap;
use std::path::Path;

struct Pending {
    count: usize,
    seen: Vec<bool>,
    xs: Vec<f64>,
    bits: u64,
    wire: u64,
    skipped: u64,
    /// Sum of the agents' degrees in the round: twice its edges.
    degrees: u64,
    /// The latest end of the round among the agents, ns.
    time_ns: u64,
}

/// One experiment being assembled.
pub struct Assembly<'a> {
    n: usize,
    d: usize,
    eval: Evaluator<'a>,
    builder: TraceBuilder,
    /// Rows seen so far: last row and the target crossing.
    pub progress: Progress,
    writer: Option<TraceWriter>,
    pending: BTreeMap<u64, Pending>,
    spare: Vec<Pending>,
    /// When the experiment started: the earliest agent's round 0, ns.
    start_ns: Option<u64>,
    /// Per agent: the round of its next iterate.
    next_round: Vec<u64>,
    log_every: u64,
    rounds: u64,
    /// Per agent: how the experiment ended and what it measured.
    pub done: Vec<Option<(Status, AgentStats)>>,
    /// The first divergence reported.
    pub divergence: Option<String>,
    index: usize,
    name: String,
    /// The run's progress bars.
    pub bars: crate::progress::Bars,
}

impl<'a> Assembly<'a> {
    /// Starts experiment `index`, creating its trace file in `dir`.
    pub fn new(
        inst: &'a Instance,
        index: usize,
        dir: &Path,
        bars: crate::progress::Bars,
    ) -> Result<Self> {
        let n = inst.plan.agents();
        Ok(Self {
            n,
            d: inst.plan.problem.dim,
            eval: Evaluator::new(&inst.problem, &inst.optimum),
            builder: TraceBuilder::default(),
            progress: Progress::toward(inst.plan.goal(inst.target_residual()), inst.plan.rounds()),
            writer: Some(TraceWriter::create(dir)?),
            pending: BTreeMap::new(),
            spare: Vec::new(),
            start_ns: None,
            next_round: vec![0; n],
            log_every: inst.plan.config.log_every,
            rounds: inst.plan.rounds(),
            done: (0..n).map(|_| None).collect(),
            divergence: None,
            index,
            name: inst.plan.experiments[index].name.clone(),
            bars,
        })
    }

    /// Rows an honest run can hold open: an agent runs at most n - 1
    /// rounds ahead of another (its distance in the graph), and at most a
    /// telemetry buffer of the other's messages can still be queued.
    fn max_pending(&self) -> usize {
        self.n + TELEMETRY_BUFFER + 1
    }

    /// Adds agent `agent`'s iterate of round `c.round` (`payload` of `d`
    /// f64, checked by the decoder); writes every row that is now
    /// complete, in round order. Each agent reports its logged rounds in
    /// order, and no more rows are held open than an honest run can make,
    /// so memory is bounded whatever an agent sends; sums saturate, so no
    /// count an agent sends can overflow them.
    pub fn iterate(&mut self, agent: usize, c: &Head, payload: &[u8]) -> Result<()> {
        let (n, d) = (self.n, self.d);
        let round = c.round;
        anyhow::ensure!(agent < n, "telemetry from unknown agent {agent}");
        let want = self.next_round[agent];
        anyhow::ensure!(
            round == want && round <= self.rounds,
            "an iterate of round {round}, expected round {want}"
        );
        if !self.pending.contains_key(&round) && self.pending.len() >= self.max_pending() {
            let (oldest, p) = self.pending.first_key_value().expect("not empty");
            let late = (0..n).find(|&a| !p.seen[a]).unwrap_or(0);
            anyhow::bail!(
                "an iterate of round {round} while agent {late} has not reported round {oldest}: more than {} rounds apart",
                self.max_pending()
            );
        }
        self.next_round[agent] = if round == self.rounds {
            u64::MAX
        } else {
            (round + self.log_every).min(self.rounds)
        };
        let spare = &mut self.spare;
        let p = self.pending.entry(round).or_insert_with(|| {
            let mut p = spare.pop().unwrap_or_else(|| Pending {
                count: 0,
                seen: vec![false; n],
                xs: vec![0.0; n * d],
                bits: 0,
                wire: 0,
                skipped: 0,
                degrees: 0,
                time_ns: 0,
            });
            p.count = 0;
            p.seen.fill(false);
            p.bits = 0;
            p.wire = 0;
            p.skipped = 0;
            p.degrees = 0;
            p.time_ns = 0;
            p
        });
        anyhow::ensure!(!p.seen[agent], "agent {agent} reported round {round} twice");
        telemetry::read_iterate(payload, &mut p.xs[agent * d..(agent + 1) * d]);
        p.seen[agent] = true;
        p.count += 1;
        p.bits = p.bits.saturating_add(c.bits);
        p.wire = p.wire.saturating_add(c.wire_bytes);
        p.skipped = p.skipped.saturating_add(c.skipped);
        // each at most the agent's degree in the graph (the decoder checks)
        p.degrees += c.degree;
        p.time_ns = p.time_ns.max(c.time_ns);
        if round == 0 {
            let t = c.time_ns;
            self.start_ns = Some(self.start_ns.map_or(t, |s| s.min(t)));
        }
        while let Some(first) = self.pending.first_entry() {
            if first.get().count < n {
                break;
            }
            let (round, p) = first.remove_entry();
            let snap = self.eval.evaluate(p.xs.chunks_exact(d));
            // every edge counted at both ends: an odd sum means agents
            // saw different round graphs
            anyhow::ensure!(
                p.degrees % 2 == 0,
                "the agents' degrees in round {round} add up to {}, odd: they disagree on the round's graph",
                p.degrees
            );
            self.builder.bits = p.bits;
            self.builder.wire_bytes = p.wire;
            self.builder.messages_skipped = p.skipped;
            self.builder.active_edges = p.degrees / 2;
            // rows come in round order, so round 0 (the start) came first
            let start = self.start_ns.unwrap_or(p.time_ns);
            self.builder.time_s = p.time_ns.saturating_sub(start) as f64 / 1e9;
            let row = self.builder.row(round, snap);
            if round == 0 {
                tracing::info!(experiment = %self.name, "experiment started");
            }
            self.progress.observe(&row);
            self.bars.set(self.index, round);
            if let Some(w) = &mut self.writer {
                w.row(&row)?;
            }
            self.spare.push(p);
        }
        Ok(())
    }

    /// Whether every agent has reported the end of the experiment.
    pub fn complete(&self) -> bool {
        self.done.iter().all(Option::is_some)
    }

    /// Flushes and closes the trace.
    pub fn finish_trace(&mut self) -> Result<()> {
        match self.writer.take() {
            Some(w) => w.finish(),
            None => Ok(()),
        }
    }
}
