//! The frames the orchestrator writes to an agent (see [`super`]): each a
//! tag byte, a little-endian u64 length and that many bytes; and the start
//! signal's clock deltas.

use std::io::Read as _;
use thiserror::Error;

/// Tag of the frame that releases an agent. Its payload (possibly empty)
/// is, per neighbour whose clock is not this agent's, the neighbour (u32)
/// and its clock minus this agent's in ns (i64), both little endian: the
/// receiver moves that neighbour's send times onto its own clock.
pub const GO: u8 = b'g';
/// Tag of the frame that carries the agent's plan.
pub const PLAN: u8 = b'p';
/// Tag of the frame that carries the agent's own samples.
pub const DATA: u8 = b'd';
/// Tag of the frame that carries the agent's own initial point.
pub const X0: u8 = b'x';
/// Tag of the frame that ends the orchestrator's hold (over zenoh, for
/// an agent that joined: what end of file is on stdin).
pub const END: u8 = b'e';
/// Tags of the answer to an agent that joined a run (besides [`DATA`],
/// [`X0`] and [`PLAN`]): the run's prefix, one neighbour's endpoint as
/// `AGENT=tcp/ADDRESS:PORT` (one frame each), and a refusal (why).
pub const PREFIX: u8 = b'n';
/// See [`PREFIX`].
pub const PEER: u8 = b'q';
/// See [`PREFIX`].
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
pub const REFUSED: u8 = b'!';
/// Tag of a build's version ([`crate::version::VERSION`]): in an agent's
/// request to join, and in the orchestrator's answer.
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
pub const VERSION: u8 = b'v';
/// Tag of the endpoint an agent that joins will listen on, in its request.
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
pub const LISTEN: u8 = b'l';
/// Tag of the agent's credentials for a run across hosts
/// ([`crate::transport::credentials`]), after its plan.
pub const CREDENTIALS: u8 = b'c';
/// Bytes before a frame's payload: the tag and the length.
const HEAD_LEN: usize = 9;

/// What the orchestrator sent before the start signal.
#[derive(Debug, Default)]
pub struct Received {
    /// The config text.
    pub plan: Option<Vec<u8>>,
    /// The agent's samples.
    pub data: Option<Vec<u8>>,
    /// The agent's initial point.
    pub x0: Option<Vec<u8>>,
    /// Its credentials for zenoh across hosts.
    pub credentials: Option<Vec<u8>>,
}

/// One frame as the orchestrator writes it.
pub fn frame(tag: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEAD_LEN + payload.len());
    out.push(tag);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// A frame, or a start signal, that cannot be read.
#[derive(Debug, Error)]
pub enum FrameError {
    /// Reading the input failed.
    #[error("{0}")]
    Read(#[source] std::io::Error),
    /// The input ended inside a frame's head.
    #[error("a control frame cut short: {0}")]
    HeadCutShort(#[source] std::io::Error),
    /// The input ended inside a frame's payload.
    #[error("a control frame cut short: {got} of {len} bytes")]
    PayloadCutShort { got: usize, len: u64 },
    /// A tag no frame has.
    #[error("unknown control frame {0:#04x}")]
    UnknownTag(u8),
    /// A start signal that is not a whole number of clock deltas.
    #[error("a start signal of {0} bytes, not a multiple of {DELTA_LEN}")]
    StartSignal(usize),
}

/// Reads the next frame of `input`: `None` at end of file between frames.
fn next_frame(mut input: impl std::io::Read) -> Result<Option<(u8, Vec<u8>)>, FrameError> {
    let mut head = [0u8; HEAD_LEN];
    // end of file between frames is the orchestrator's stop; inside one,
    // a frame cut short
    loop {
        match input.read(&mut head[..1]) {
            Ok(0) => return Ok(None),
            Ok(_) => break,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(FrameError::Read(e)),
        }
    }
    input
        .read_exact(&mut head[1..])
        .map_err(FrameError::HeadCutShort)?;
    let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
    // read what arrives, not what the length promises: a damaged length
    // cannot make the agent allocate more than was sent
    let mut payload = Vec::new();
    (&mut input)
        .take(len)
        .read_to_end(&mut payload)
        .map_err(FrameError::Read)?;
    if payload.len() as u64 != len {
        return Err(FrameError::PayloadCutShort {
            got: payload.len(),
            len,
        });
    }
    Ok(Some((head[0], payload)))
}

/// Every frame of `bytes` (a message that holds several, such as the
/// answer to an agent that joined).
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
pub fn parse_frames(mut bytes: &[u8]) -> Result<Vec<(u8, Vec<u8>)>, FrameError> {
    let mut out = Vec::new();
    while let Some(f) = next_frame(&mut bytes)? {
        out.push(f);
    }
    Ok(out)
}

/// Bytes of one neighbour's clock delta in the start signal.
const DELTA_LEN: usize = 12;

/// The start signal's payload for `deltas` (neighbour, its clock minus
/// the receiver's).
pub fn go_payload(deltas: &[(usize, i64)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(deltas.len() * DELTA_LEN);
    for &(j, d) in deltas {
        out.extend_from_slice(&(j as u32).to_le_bytes());
        out.extend_from_slice(&d.to_le_bytes());
    }
    out
}

/// The start signal's clock deltas (what [`go_payload`] wrote).
pub(crate) fn parse_deltas(b: &[u8]) -> Result<Vec<(usize, i64)>, FrameError> {
    if !b.len().is_multiple_of(DELTA_LEN) {
        return Err(FrameError::StartSignal(b.len()));
    }
    Ok(b.chunks_exact(DELTA_LEN)
        .map(|c| {
            let j = u32::from_le_bytes(c[..4].try_into().expect("4 bytes"));
            let d = i64::from_le_bytes(c[4..].try_into().expect("8 bytes"));
            (j as usize, d)
        })
        .collect())
}

/// Every frame of `input` in turn, until end of file between frames.
pub(crate) fn read_frames(
    mut input: impl std::io::Read,
    mut each: impl FnMut(u8, Vec<u8>) -> Result<(), FrameError>,
) -> Result<(), FrameError> {
    while let Some((tag, payload)) = next_frame(&mut input)? {
        each(tag, payload)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_all(input: &[u8]) -> Result<(), FrameError> {
        read_frames(input, |tag, _| match tag {
            GO | PLAN | DATA | X0 => Ok(()),
            t => Err(FrameError::UnknownTag(t)),
        })
    }

    #[test]
    fn bad_frames_are_errors_not_panics() {
        let mut cut = frame(PLAN, b"abcde");
        cut.truncate(cut.len() - 3);
        assert!(
            matches!(
                read_all(&cut),
                Err(FrameError::PayloadCutShort { got: 2, len: 5 })
            ),
            "cut short"
        );
        // a length of 2^64 - 1 with nothing behind it allocates nothing
        let huge = read_all(b"d\xff\xff\xff\xff\xff\xff\xff\xff");
        assert!(matches!(
            huge,
            Err(FrameError::PayloadCutShort { got: 0, .. })
        ));
        let head = read_all(b"p\x01").unwrap_err();
        assert!(matches!(head, FrameError::HeadCutShort(_)), "{head}");
        assert!(read_all(b"").is_ok());
        let delta = parse_deltas(&[0u8; 13]).unwrap_err();
        assert_eq!(
            delta.to_string(),
            "a start signal of 13 bytes, not a multiple of 12"
        );
    }

    #[test]
    fn clock_deltas_round_trip() {
        let d = [(3usize, -5_000_000_000i64), (0, 17)];
        assert_eq!(parse_deltas(&go_payload(&d)).unwrap(), d.to_vec());
        assert!(parse_deltas(&[]).unwrap().is_empty());
    }
}
