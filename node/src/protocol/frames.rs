//! The control frames the orchestrator sends an agent (on its stdin, or
//! over zenoh to an agent that joined): a tag byte, a little-endian u64
//! length, the payload. See `control` for what each means to the agent.

pub use crate::control::{CREDENTIALS, DATA, END, GO, PEER, PLAN, PREFIX, X0, frame, go_payload};

use super::Credentials;

/// The frame that hands an agent its session's credentials.
#[cfg(feature = "zenoh")]
pub fn credentials(c: &Credentials) -> Vec<u8> {
    frame(CREDENTIALS, &c.to_bytes())
}

/// Without zenoh there are no credentials to hand over.
#[cfg(not(feature = "zenoh"))]
pub fn credentials(c: &Credentials) -> Vec<u8> {
    match *c {}
}
