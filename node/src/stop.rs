//! An agent's stop token: a stop asked of this agent (the orchestrator
//! closed its stdin, or sent END over zenoh) or a signal to its process.
//! The round loop, every wait and every transport poll it at least every
//! 100 ms; clones share one request.

use crate::signals;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A stop request, shared by its clones.
#[derive(Clone, Debug, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// A token nobody has asked to stop yet (signals still count).
    #[cfg(test)]
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks every holder of this token to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked of this token, or a signal arrived.
    #[inline]
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed) || signals::received().is_some()
    }

    /// What asked to stop: a signal, else the orchestrator (gone, or done
    /// with this agent).
    pub fn cause(&self) -> StopCause {
        signals::received().map_or(StopCause::Orchestrator, StopCause::Signal)
    }
}

/// What asked an agent to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    /// This signal arrived.
    Signal(i32),
    /// The orchestrator closed the agent's stdin (or sent END), or left.
    Orchestrator,
}

impl std::fmt::Display for StopCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            StopCause::Signal(libc::SIGTERM) => f.write_str("SIGTERM"),
            StopCause::Signal(libc::SIGINT) => f.write_str("SIGINT"),
            StopCause::Signal(s) => write!(f, "signal {s}"),
            StopCause::Orchestrator => f.write_str("the orchestrator went away"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_reaches_every_clone_and_no_other_token() {
        let a = Stop::new();
        let b = a.clone();
        let other = Stop::new();
        assert!(!b.requested());
        a.request();
        assert!(b.requested(), "a clone sees the request");
        assert!(!other.requested(), "another agent's token does not");
        assert_eq!(a.cause().to_string(), "the orchestrator went away");
        assert_eq!(StopCause::Signal(libc::SIGTERM).to_string(), "SIGTERM");
        assert_eq!(StopCause::Signal(1).to_string(), "signal 1");
    }
}
