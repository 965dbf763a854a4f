//! The orchestrator's hold on an agent it started, through the agent's
//! stdin (which launch prefixes such as `ip netns exec` and `ssh` pass
//! on). The orchestrator writes frames, each a tag byte, a little-endian
//! u32 length and that many bytes:
//!
//! - [`PLAN`]: what the agent runs (the run's config), sent first, so an
//!   agent on another host needs no copy of the run folder;
//! - [`GO`] (empty): start round 0. The orchestrator sends it once every
//!   agent has connected, so no agent's first wait for a neighbour
//!   includes that neighbour's (or its neighbours') start-up.
//!
//! End of file means stop, or, after the last experiment, that the agent
//! may exit. A frame that cannot be read is treated as end of file.

use crate::signals;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

static GATED: AtomicBool = AtomicBool::new(false);
static GO_SEEN: AtomicBool = AtomicBool::new(false);
static CLOSED: AtomicBool = AtomicBool::new(false);
static PLAN_FRAME: Mutex<Option<Vec<u8>>> = Mutex::new(None);
static PLAN_READY: Condvar = Condvar::new();

/// Tag of the frame that releases an agent.
pub const GO: u8 = b'g';
/// Tag of the frame that carries the agent's plan.
pub const PLAN: u8 = b'p';
/// The largest frame an agent accepts (an agent's data, at most).
pub const MAX_FRAME: usize = 1 << 31;

/// One frame as the orchestrator writes it.
pub fn frame(tag: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(5 + payload.len());
    out.push(tag);
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

fn read_frames(mut input: impl std::io::Read) -> Result<(), String> {
    loop {
        let mut head = [0u8; 5];
        match input.read_exact(&mut head) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e.to_string()),
        }
        let len = u32::from_le_bytes(head[1..5].try_into().expect("4 bytes")) as usize;
        if len > MAX_FRAME {
            return Err(format!("a control frame of {len} bytes"));
        }
        let mut payload = vec![0u8; len];
        input.read_exact(&mut payload).map_err(|e| e.to_string())?;
        match head[0] {
            GO => GO_SEEN.store(true, Ordering::SeqCst),
            PLAN => {
                *PLAN_FRAME.lock().unwrap_or_else(|p| p.into_inner()) = Some(payload);
                PLAN_READY.notify_all();
            }
            t => return Err(format!("unknown control frame {t:#04x}")),
        }
    }
}

/// Watches stdin from now on (agents started by the orchestrator).
pub fn watch_stdin() {
    GATED.store(true, Ordering::SeqCst);
    std::thread::spawn(|| {
        let stdin = std::io::stdin().lock();
        if let Err(e) = read_frames(std::io::BufReader::new(stdin)) {
            eprintln!("control: {e}; stopping");
        }
        CLOSED.store(true, Ordering::SeqCst);
        PLAN_READY.notify_all();
        signals::request();
    });
}

/// Whether the orchestrator closed our stdin.
pub fn closed() -> bool {
    CLOSED.load(Ordering::SeqCst)
}

/// Waits for the plan frame; gives up when stdin closes or after `timeout`.
pub fn wait_for_plan(timeout: Duration) -> Result<Vec<u8>, String> {
    let start = Instant::now();
    let mut g = PLAN_FRAME.lock().unwrap_or_else(|p| p.into_inner());
    loop {
        if let Some(p) = g.take() {
            return Ok(p);
        }
        if closed() {
            return Err("stdin closed before the orchestrator sent the plan".into());
        }
        let left = timeout
            .checked_sub(start.elapsed())
            .ok_or_else(|| format!("the orchestrator sent no plan within {timeout:?}"))?;
        g = PLAN_READY
            .wait_timeout(g, left.min(Duration::from_millis(100)))
            .unwrap_or_else(|p| p.into_inner())
            .0;
    }
}

/// Waits until the orchestrator releases this agent (at once when stdin
/// is not watched: a round loop driven by a test). Gives up on a stop
/// request or after `timeout`.
pub fn wait_for_go(timeout: Duration) -> Result<(), String> {
    if !GATED.load(Ordering::SeqCst) {
        return Ok(());
    }
    let start = Instant::now();
    while !GO_SEEN.load(Ordering::SeqCst) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_frames_are_errors_not_panics() {
        assert!(read_frames(&b"x\0\0\0\0"[..]).is_err(), "unknown tag");
        assert!(read_frames(&b"p\x05\0\0\0ab"[..]).is_err(), "cut short");
        assert!(read_frames(&b"p\xff\xff\xff\xff"[..]).is_err(), "too long");
        assert_eq!(read_frames(&b""[..]), Ok(()));
    }
}
