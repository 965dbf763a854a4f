//! The orchestrator's hold on an agent it started, through the agent's
//! stdin (which launch prefixes such as `ip netns exec` and `ssh` pass
//! on). The orchestrator writes frames, each a tag byte, a little-endian
//! u64 length and that many bytes:
//!
//! - [`DATA`], [`X0`]: the agent's own samples (LIBSVM text) and initial
//!   point (one CSV row), when the config reads files;
//! - [`PLAN`]: what the agent runs (the run's config, as
//!   `Plan::agent_share` writes it), after its data: an agent on another
//!   host needs no copy of the run folder, and no agent reads another
//!   agent's files;
//! - [`GO`] (empty): start round 0. The orchestrator sends it once every
//!   agent has connected, so no agent's first wait for a neighbour
//!   includes that neighbour's (or its neighbours') start-up.
//!
//! An agent that joined a run on its own (`cpsgd-node --join`) has no
//! such stdin: it gets the same frames over zenoh, and [`END`] stands for
//! end of file.
//!
//! End of file means stop, or, after the last experiment, that the agent
//! may exit. A frame that cannot be read is treated as end of file.
//!
//! What the frames deliver lands in the agent's [`Control`], made by its
//! main and handed to the round loop and to the thread that feeds it (the
//! stdin reader, or the zenoh control subscriber of an agent that joined).

mod frames;

pub use frames::{
    CREDENTIALS, DATA, END, FrameError, GO, PEER, PLAN, PREFIX, Received, X0, frame, go_payload,
};
#[cfg(feature = "zenoh")]
pub use frames::{LISTEN, REFUSED, VERSION, parse_frames};

use crate::error::{NodeError, stopped};
use crate::stop::Stop;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why the orchestrator's hold gave an agent nothing to run.
#[derive(Debug, Error)]
pub enum ControlError {
    /// End of file (or [`END`]) before the plan frame.
    #[error("stdin closed before the orchestrator sent the plan")]
    ClosedBeforePlan,
    /// No plan frame in time.
    #[error("the orchestrator sent no plan within {0:?}")]
    NoPlan(Duration),
    /// No start signal in time.
    #[error("the orchestrator did not start the run within {0:?}")]
    NoStart(Duration),
}

/// One agent's hold by its orchestrator: the start gate, what arrived
/// before the start (plan, data, x0, credentials, clock deltas) and the
/// agent's stop token. Clones share it.
#[derive(Clone, Debug, Default)]
pub struct Control(Arc<Shared>);

#[derive(Debug, Default)]
struct Shared {
    /// Round 0 waits for [`GO`] (an agent held by an orchestrator).
    gated: AtomicBool,
    go_seen: AtomicBool,
    closed: AtomicBool,
    received: Mutex<Received>,
    plan_ready: Condvar,
    /// From the start signal: per neighbour on another host, its clock
    /// minus this agent's, ns.
    clock_deltas: Mutex<Vec<(usize, i64)>>,
    stop: Stop,
}

impl Control {
    /// A hold with no gate: round 0 starts at once (a round loop driven
    /// by a test) until [`Control::gate`].
    pub fn new() -> Self {
        Self::default()
    }

    /// The agent's stop token (closing the hold requests a stop).
    pub fn stop(&self) -> &Stop {
        &self.0.stop
    }

    /// From now on the start of round 0 waits for [`GO`] (agents started
    /// by the orchestrator, or that joined it).
    pub fn gate(&self) {
        self.0.gated.store(true, Ordering::SeqCst);
    }

    /// Takes one frame from the orchestrator. [`END`] (over zenoh, where
    /// there is no end of file) closes the hold.
    pub fn apply(&self, tag: u8, payload: Vec<u8>) -> Result<(), FrameError> {
        let mut got = self.0.received.lock().unwrap_or_else(|p| p.into_inner());
        match tag {
            GO => {
                let deltas = frames::parse_deltas(&payload)?;
                *self
                    .0
                    .clock_deltas
                    .lock()
                    .unwrap_or_else(|p| p.into_inner()) = deltas;
                self.0.go_seen.store(true, Ordering::SeqCst);
            }
            PLAN => {
                got.plan = Some(payload);
                self.0.plan_ready.notify_all();
            }
            DATA => got.data = Some(payload),
            CREDENTIALS => got.credentials = Some(payload),
            X0 => got.x0 = Some(payload),
            END => {
                drop(got);
                self.close();
            }
            t => return Err(FrameError::UnknownTag(t)),
        }
        Ok(())
    }

    /// The orchestrator is done with this agent, or gone: as end of file.
    pub fn close(&self) {
        self.0.closed.store(true, Ordering::SeqCst);
        self.0.plan_ready.notify_all();
        self.0.stop.request();
    }

    /// Whether the orchestrator closed the hold.
    pub fn closed(&self) -> bool {
        self.0.closed.load(Ordering::SeqCst)
    }

    /// Gates the start and reads stdin's frames into this hold on a
    /// thread of their own (agents started by the orchestrator).
    pub fn watch_stdin(&self) {
        self.gate();
        let control = self.clone();
        std::thread::spawn(move || {
            let stdin = std::io::BufReader::new(std::io::stdin().lock());
            if let Err(e) = frames::read_frames(stdin, |tag, payload| control.apply(tag, payload)) {
                eprintln!("control: {e}; stopping");
            }
            control.close();
        });
    }

    /// Waits for the plan frame (the agent's data came before it); gives
    /// up when the hold closes or after `timeout`.
    pub fn wait_for_plan(&self, timeout: Duration) -> Result<Received, ControlError> {
        let start = Instant::now();
        let mut g = self.0.received.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if g.plan.is_some() {
                return Ok(std::mem::take(&mut *g));
            }
            if self.closed() {
                return Err(ControlError::ClosedBeforePlan);
            }
            let left = timeout
                .checked_sub(start.elapsed())
                .ok_or(ControlError::NoPlan(timeout))?;
            g = self
                .0
                .plan_ready
                .wait_timeout(g, left.min(Duration::from_millis(100)))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// Waits until the orchestrator releases this agent (at once when the
    /// start is not gated). Gives up on a stop request or after `timeout`.
    pub fn wait_for_go(&self, timeout: Duration) -> Result<(), NodeError> {
        if !self.0.gated.load(Ordering::SeqCst) {
            return Ok(());
        }
        let start = Instant::now();
        while !self.0.go_seen.load(Ordering::SeqCst) {
            if self.0.stop.requested() {
                return Err(stopped(&self.0.stop));
            }
            if start.elapsed() > timeout {
                return Err(ControlError::NoStart(timeout).into());
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        Ok(())
    }

    /// Per slot of `neighbors`: that neighbour's clock minus this agent's,
    /// as the start signal gave it (0: the same clock).
    pub fn clock_deltas(&self, neighbors: &[usize]) -> Vec<i64> {
        let d = self
            .0
            .clock_deltas
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        neighbors
            .iter()
            .map(|j| d.iter().find(|(k, _)| k == j).map_or(0, |(_, v)| *v))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_fill_the_hold_and_end_closes_it() {
        let control = Control::new();
        control.gate();
        control.apply(DATA, b"1 1:2".to_vec()).unwrap();
        control.apply(PLAN, b"seed = 3".to_vec()).unwrap();
        control.apply(GO, go_payload(&[(4, -9), (2, 5)])).unwrap();
        let got = control.wait_for_plan(Duration::from_secs(1)).unwrap();
        assert_eq!(got.plan.as_deref(), Some(&b"seed = 3"[..]));
        assert_eq!(got.data.as_deref(), Some(&b"1 1:2"[..]));
        assert_eq!(control.clock_deltas(&[2, 3, 4]), [5, 0, -9]);
        control.wait_for_go(Duration::from_secs(1)).unwrap();
        assert!(!control.stop().requested());
        let unknown = control.apply(b'?', Vec::new()).unwrap_err();
        assert_eq!(unknown.to_string(), "unknown control frame 0x3f");
        control.apply(END, Vec::new()).unwrap();
        assert!(control.closed() && control.stop().requested());
        // another agent's hold is its own
        assert!(!Control::new().stop().requested());
    }

    #[test]
    fn a_gated_start_ends_on_a_stop_or_its_deadline() {
        let control = Control::new();
        control.wait_for_go(Duration::ZERO).unwrap();
        control.gate();
        let late = control.wait_for_go(Duration::from_millis(5)).unwrap_err();
        assert!(
            matches!(late, NodeError::Control(ControlError::NoStart(_))),
            "{late}"
        );
        let plan = control.wait_for_plan(Duration::from_millis(5)).unwrap_err();
        assert!(matches!(plan, ControlError::NoPlan(_)), "{plan}");
        control.close();
        let stopped = control.wait_for_go(Duration::from_secs(5)).unwrap_err();
        assert!(matches!(stopped, NodeError::Stopped(_)), "{stopped}");
        let closed = control.wait_for_plan(Duration::from_secs(5)).unwrap_err();
        assert!(matches!(closed, ControlError::ClosedBeforePlan), "{closed}");
    }
}
