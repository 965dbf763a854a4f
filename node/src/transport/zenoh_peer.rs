//! The zenoh transport, for agents on different hosts: each agent puts its
//! messages on its own key `cpsgd/<prefix>/a<i>` through one reliable
//! publisher with `CongestionControl::Block` (a full link is back-pressure,
//! never loss), and subscribes to each neighbour's key. A subscription's
//! callback queues the sample for the round loop (in order per sender) and
//! wakes it through an eventfd, so one `poll(2)` can wait for zenoh and
//! iceoryx2 neighbours at once.
//!
//! Start-up: an agent declares its subscriptions, then its liveliness
//! token. Declarations travel in order on a link, so once this agent sees
//! a neighbour's token it also knows that neighbour's subscription, and a
//! put reaches it. Nothing is sent before every neighbour's token is seen.
//! A token that disappears later (the neighbour's session closed: it
//! exited, or its host became unreachable) fails the wait for that
//! neighbour once its queued messages are read.

use super::zenoh_session::{self, Session};
use super::{Transport, TransportError};
use crate::clock;
use ::zenoh::Wait as _;
use ::zenoh::bytes::ZBytes;
use ::zenoh::qos::CongestionControl;
use ::zenoh::sample::{Sample, SampleKind};
use shared::wire::{HEADER_LEN, MessageHeader};
use std::collections::VecDeque;
use std::os::fd::{AsRawFd as _, FromRawFd as _, OwnedFd};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Messages queued per neighbour before it counts as a protocol breach: a
/// neighbour is at most one round ahead (two messages, plus an abort
/// notice), so a correct one never gets near this.
const INBOX_CAP: usize = 16;

/// The key agent `i` publishes its messages on.
pub fn outbox_key(prefix: &str, i: usize) -> String {
    zenoh_session::key(prefix, &format!("a{i}"))
}

/// The liveliness token of agent `i`.
pub fn alive_key(prefix: &str, i: usize) -> String {
    zenoh_session::key(prefix, &format!("alive/a{i}"))
}

/// A non-blocking eventfd: the wake-up of a waiting round loop.
#[derive(Debug)]
pub struct Wake(OwnedFd);

impl Wake {
    fn new() -> Result<Self, TransportError> {
        // SAFETY: eventfd has no pointer arguments; the result is checked.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(TransportError(format!(
                "cannot create an eventfd: {}",
                std::io::Error::last_os_error()
            )));
        }
        // SAFETY: `fd` is a fresh descriptor that nothing else owns.
        Ok(Self(unsafe { OwnedFd::from_raw_fd(fd) }))
    }

    fn notify(&self) {
        let one = 1u64.to_ne_bytes();
        // SAFETY: writes 8 bytes from a valid buffer to our own eventfd; a
        // full counter (never reached) only loses a redundant wake-up.
        unsafe { libc::write(self.0.as_raw_fd(), one.as_ptr().cast(), 8) };
    }

    fn drain(&self) {
        let mut buf = [0u8; 8];
        // SAFETY: reads at most 8 bytes into a valid buffer; non-blocking.
        unsafe { libc::read(self.0.as_raw_fd(), buf.as_mut_ptr().cast(), 8) };
    }

    /// The descriptor to poll for input.
    pub fn fd(&self) -> i32 {
        self.0.as_raw_fd()
    }
}

#[derive(Debug, Default)]
struct Slot {
    queue: VecDeque<ZBytes>,
    /// Whether the neighbour's token has been seen, and whether it is gone.
    seen: bool,
    gone: bool,
    overflow: bool,
}

/// What the subscription callbacks share with the round loop.
#[derive(Debug)]
struct Inbox {
    slots: Mutex<Vec<Slot>>,
    wake: Wake,
}

impl Inbox {
    fn with<R>(&self, f: impl FnOnce(&mut Vec<Slot>) -> R) -> R {
        // a callback never panics while holding the lock; recover anyway
        let mut g = self.slots.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut g)
    }

    fn push(&self, slot: usize, payload: ZBytes) {
        self.with(|s| {
            let s = &mut s[slot];
            if s.queue.len() >= INBOX_CAP {
                s.overflow = true;
            } else {
                s.queue.push_back(payload);
            }
        });
        self.wake.notify();
    }

    fn liveliness(&self, slot: usize, kind: SampleKind) {
        self.with(|s| match kind {
            SampleKind::Put => s[slot].seen = true,
            SampleKind::Delete => s[slot].gone = true,
        });
        self.wake.notify();
    }
}

/// [`Transport`] over zenoh for some or all of an agent's neighbour slots.
pub struct ZenohTransport {
    id: usize,
    /// Neighbour of each slot this transport serves.
    neighbors: Vec<usize>,
    _session: Session,
    publisher: ::zenoh::pubsub::Publisher<'static>,
    _subscribers: Vec<::zenoh::pubsub::Subscriber<()>>,
    _alive: ::zenoh::pubsub::Subscriber<()>,
    _token: ::zenoh::liveliness::LivelinessToken,
    inbox: Arc<Inbox>,
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport")
            .field("id", &self.id)
            .field("neighbors", &self.neighbors)
            .finish()
    }
}

impl ZenohTransport {
    /// Opens agent `id`'s zenoh side on `session` (listening on its own
    /// endpoint, connected to those of the neighbours it dials): a
    /// subscription to each of `neighbors` (in slot order), then its
    /// liveliness token.
    pub fn open(
        session: &Session,
        prefix: &str,
        id: usize,
        neighbors: &[usize],
    ) -> Result<Self, TransportError> {
        let session = session.clone();
        let inbox = Arc::new(Inbox {
            slots: Mutex::new((0..neighbors.len()).map(|_| Slot::default()).collect()),
            wake: Wake::new()?,
        });
        let zerr = |what: &str, e: ::zenoh::Error| TransportError(format!("{what}: {e}"));
        let mut subscribers = Vec::with_capacity(neighbors.len());
        for (slot, &j) in neighbors.iter().enumerate() {
            let inbox = inbox.clone();
            subscribers.push(
                session
                    .declare_subscriber(outbox_key(prefix, j))
                    .callback(move |s: Sample| inbox.push(slot, s.payload().clone()))
                    .wait()
                    .map_err(|e| zerr(&format!("cannot subscribe to agent {j}"), e))?,
            );
        }
        let alive = {
            let inbox = inbox.clone();
            let nb = neighbors.to_vec();
            let root = alive_key(prefix, 0);
            let root = root.trim_end_matches("a0").to_string();
            session
                .liveliness()
                .declare_subscriber(format!("{root}*"))
                .history(true)
                .callback(move |s: Sample| {
                    let who = s
                        .key_expr()
                        .as_str()
                        .strip_prefix(root.as_str())
                        .and_then(|k| k.strip_prefix('a'))
                        .and_then(|k| k.parse::<usize>().ok());
                    if let Some(slot) = who.and_then(|j| nb.iter().position(|&n| n == j)) {
                        inbox.liveliness(slot, s.kind());
                    }
                })
                .wait()
                .map_err(|e| zerr("cannot watch the neighbours' liveliness", e))?
        };
        let publisher = session
            .declare_publisher(outbox_key(prefix, id))
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| zerr("cannot declare the publisher", e))?;
        let token = session
            .liveliness()
            .declare_token(alive_key(prefix, id))
            .wait()
            .map_err(|e| zerr("cannot declare the liveliness token", e))?;
        Ok(Self {
            id,
            neighbors: neighbors.to_vec(),
            _session: session,
            publisher,
            _subscribers: subscribers,
            _alive: alive,
            _token: token,
            inbox,
        })
    }

    /// The descriptor that becomes readable when a message or a liveliness
    /// change arrives.
    pub fn wake_fd(&self) -> i32 {
        self.inbox.wake.fd()
    }

    /// Consumes pending wake-ups (before checking for messages).
    pub fn drain_wake(&self) {
        self.inbox.wake.drain();
    }

    /// Whether a slot not in `have` has a message queued or a closed
    /// neighbour to report.
    pub fn any_pending(&self, have: &[bool]) -> bool {
        self.inbox.with(|s| {
            s.iter()
                .zip(have.iter().chain(std::iter::repeat(&false)))
                .any(|(s, &h)| !h && (!s.queue.is_empty() || s.gone || s.overflow))
        })
    }

    /// Whether every neighbour's token has been seen.
    pub fn all_seen(&self) -> bool {
        self.inbox.with(|s| s.iter().all(|s| s.seen))
    }

    /// Sends bytes already laid out as header then payload.
    pub fn put(&self, message: Vec<u8>) -> Result<(), TransportError> {
        if self.neighbors.is_empty() {
            return Ok(());
        }
        self.publisher
            .put(message)
            .wait()
            .map_err(|e| TransportError(format!("zenoh put failed: {e}")))
    }
}

impl Transport for ZenohTransport {
    fn connect(&mut self, timeout: Duration) -> Result<(), TransportError> {
        let start = Instant::now();
        loop {
            self.drain_wake();
            if self.all_seen() {
                return Ok(());
            }
            if crate::signals::requested() {
                return Err(TransportError("stopped during start-up".into()));
            }
            if start.elapsed() > timeout {
                let missing: Vec<usize> = self.inbox.with(|s| {
                    s.iter()
                        .zip(&self.neighbors)
                        .filter(|(s, _)| !s.seen)
                        .map(|(_, &j)| j)
                        .collect()
                });
                return Err(TransportError(format!(
                    "agent {}: start-up barrier timed out after {timeout:?}: no zenoh session of agent(s) {missing:?}",
                    self.id
                )));
            }
            poll_in(&[self.wake_fd()], Duration::from_millis(50))?;
        }
    }

    fn send<E>(
        &mut self,
        mut header: MessageHeader,
        len: usize,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError> {
        let mut msg = vec![0u8; HEADER_LEN + len];
        if let Err(e) = fill(&mut msg[HEADER_LEN..]) {
            return Ok(Err(e));
        }
        header.send_time_ns = clock::now_ns();
        msg[..HEADER_LEN].copy_from_slice(&header.to_bytes());
        self.put(msg)?;
        Ok(Ok(()))
    }

    fn receive<R>(
        &mut self,
        slot: usize,
        f: impl FnOnce(MessageHeader, &[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        let peer = self.neighbors[slot];
        let next = self.inbox.with(|s| {
            let s = &mut s[slot];
            match s.queue.pop_front() {
                Some(m) => Ok(Some(m)),
                None if s.overflow => Err(TransportError(format!(
                    "agent {peer} sent more than {INBOX_CAP} messages ahead of the round"
                ))),
                None if s.gone => Err(TransportError(format!(
                    "agent {peer}'s zenoh session closed (it exited, or its host is unreachable)"
                ))),
                None => Ok(None),
            }
        })?;
        let Some(m) = next else { return Ok(None) };
        let bytes = m.to_bytes();
        if bytes.len() < HEADER_LEN {
            return Err(TransportError(format!(
                "agent {peer} sent a message of {} bytes, shorter than a header",
                bytes.len()
            )));
        }
        let h = MessageHeader::from_bytes(&bytes[..HEADER_LEN])
            .map_err(|e| TransportError(format!("agent {peer}: {e}")))?;
        Ok(Some(f(h, &bytes[HEADER_LEN..])))
    }

    fn wait(&mut self, have: &[bool], timeout: Duration) -> Result<(), TransportError> {
        // drain, check, block: a callback after the drain wakes the poll
        self.drain_wake();
        if self.any_pending(have) {
            return Ok(());
        }
        poll_in(&[self.wake_fd()], timeout)
    }
}

/// Waits until one of `fds` is readable, or `timeout` passes.
pub fn poll_in(fds: &[i32], timeout: Duration) -> Result<(), TransportError> {
    let mut p: [libc::pollfd; 2] = [libc::pollfd {
        fd: -1,
        events: 0,
        revents: 0,
    }; 2];
    let n = fds.len().min(2);
    for (slot, &fd) in p.iter_mut().zip(fds) {
        slot.fd = fd;
        slot.events = libc::POLLIN;
    }
    // rounded up: a sub-millisecond wait must not become a busy loop
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
    // SAFETY: `p` holds `n` valid pollfd structures.
    let r = unsafe { libc::poll(p.as_mut_ptr(), n as libc::nfds_t, ms) };
    if r < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(TransportError(format!("poll failed: {e}")));
        }
    }
    Ok(())
}
