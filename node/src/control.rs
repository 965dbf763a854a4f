//! The orchestrator's hold on an agent it started, through the agent's
//! stdin. A `g` byte releases the agent to start round 0: the orchestrator
//! sends it once every agent has connected, so no agent's first wait for a
//! neighbour includes that neighbour's (or its neighbours') start-up. End
//! of file means stop, or, after the last experiment, that the agent may
//! exit.

use crate::signals;
use std::io::Read as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static GATED: AtomicBool = AtomicBool::new(false);
static GO: AtomicBool = AtomicBool::new(false);
static CLOSED: AtomicBool = AtomicBool::new(false);

/// The byte that releases an agent.
pub const GO_BYTE: u8 = b'g';

/// Watches stdin from now on (agents started by the orchestrator).
pub fn watch_stdin() {
    GATED.store(true, Ordering::SeqCst);
    std::thread::spawn(|| {
        let mut buf = [0u8; 64];
        let mut stdin = std::io::stdin();
        while let Ok(n) = stdin.read(&mut buf) {
            if n == 0 {
                break;
            }
            if buf[..n].contains(&GO_BYTE) {
                GO.store(true, Ordering::SeqCst);
            }
        }
        CLOSED.store(true, Ordering::SeqCst);
        signals::request();
    });
}

/// Whether the orchestrator closed our stdin.
pub fn closed() -> bool {
    CLOSED.load(Ordering::SeqCst)
}

/// Waits until the orchestrator releases this agent (at once when stdin
/// is not watched: a round loop driven by a test). Gives up on a stop
/// request or after `timeout`.
pub fn wait_for_go(timeout: Duration) -> Result<(), String> {
    if !GATED.load(Ordering::SeqCst) {
        return Ok(());
    }
    let start = Instant::now();
    while !GO.load(Ordering::SeqCst) {
        if signals::requested() {
            return Err("stopped before the start".into());
        }
        if start.elapsed() > timeout {
            return Err(format!(
                "the orchestrator did not start the run within {timeout:?}"
            ));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Ok(())
}
