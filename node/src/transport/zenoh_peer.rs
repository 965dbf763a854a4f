//! The zenoh transport, for agents on different hosts: agent `i` puts its
//! messages for neighbour `j` on the key `cpsgd/<prefix>/a<i>/to/a<j>`,
//! through one reliable publisher per neighbour with
//! `CongestionControl::Block` (a full link is back-pressure, never loss),
//! and subscribes to the key of each neighbour's messages for it. One key
//! per ordered pair keeps the order of a pair's messages (zenoh orders a
//! publisher's samples), and a message for one neighbour alone (a graph
//! that changes, [`Transport::send_to`]) crosses the network only to it.
//! A message for several neighbours is one buffer, shared by their puts. A
//! subscription's callback queues the sample for the round loop and wakes
//! it through an eventfd, so one `poll(2)` can wait for zenoh and iceoryx2
//! neighbours at once.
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
use crate::stop::Stop;
use ::zenoh::Wait as _;
use ::zenoh::bytes::ZBytes;
use ::zenoh::qos::CongestionControl;
use ::zenoh::sample::{Sample, SampleKind};
use shared::wire::{HEADER_LEN, MessageHeader};
use std::collections::VecDeque;
use std::os::fd::{AsRawFd as _, FromRawFd as _, OwnedFd};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Messages queued per neighbour before it counts as a protocol breach, at
/// least: on a fixed graph a neighbour is at most one round ahead (two
/// messages, plus an abort notice), so a correct one never gets near this.
/// On a changing graph the caller asks for more (`names::outbox_buffer`).
const INBOX_CAP: usize = 16;

/// The key agent `i` puts its messages for agent `j` on.
pub fn outbox_key(prefix: &str, i: usize, j: usize) -> String {
    zenoh_session::key(prefix, &format!("a{i}/to/a{j}"))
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
            return Err(TransportError::refused(
                "cannot create an eventfd",
                std::io::Error::last_os_error(),
            ));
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
    /// Messages a slot may queue.
    cap: usize,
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
            if s.queue.len() >= self.cap {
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
    /// One per neighbour slot.
    publishers: Vec<::zenoh::pubsub::Publisher<'static>>,
    _subscribers: Vec<::zenoh::pubsub::Subscriber<()>>,
    _alive: ::zenoh::pubsub::Subscriber<()>,
    _token: ::zenoh::liveliness::LivelinessToken,
    inbox: Arc<Inbox>,
    stop: Stop,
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
    /// subscription to each of `neighbors` (in slot order) holding up to
    /// `capacity` messages (at least [`INBOX_CAP`]), a publisher to each,
    /// then its liveliness token. The start-up barrier gives up on `stop`.
    pub fn open(
        session: &Session,
        prefix: &str,
        id: usize,
        neighbors: &[usize],
        capacity: usize,
        stop: &Stop,
    ) -> Result<Self, TransportError> {
        let session = session.clone();
        let inbox = Arc::new(Inbox {
            slots: Mutex::new((0..neighbors.len()).map(|_| Slot::default()).collect()),
            wake: Wake::new()?,
            cap: capacity.max(INBOX_CAP),
        });
        let zerr = |what: &str, e: ::zenoh::Error| TransportError::refused(what, e);
        let mut subscribers = Vec::with_capacity(neighbors.len());
        for (slot, &j) in neighbors.iter().enumerate() {
            let inbox = inbox.clone();
            subscribers.push(
                session
                    .declare_subscriber(outbox_key(prefix, j, id))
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
        let mut publishers = Vec::with_capacity(neighbors.len());
        let (express, priority) = zenoh_session::publisher_options()?;
        for &j in neighbors {
            publishers.push(
                session
                    .declare_publisher(outbox_key(prefix, id, j))
                    .congestion_control(CongestionControl::Block)
                    .express(express)
                    .priority(priority)
                    .wait()
                    .map_err(|e| zerr(&format!("cannot declare the publisher to agent {j}"), e))?,
            );
        }
        let token = session
            .liveliness()
            .declare_token(alive_key(prefix, id))
            .wait()
            .map_err(|e| zerr("cannot declare the liveliness token", e))?;
        Ok(Self {
            id,
            neighbors: neighbors.to_vec(),
            _session: session,
            publishers,
            _subscribers: subscribers,
            _alive: alive,
            _token: token,
            inbox,
            stop: stop.clone(),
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

    /// Sends bytes already laid out as header then payload to the
    /// neighbour slots `to` marks (`None`: all); one buffer for all of them.
    pub fn put(&self, message: Vec<u8>, to: Option<&[bool]>) -> Result<(), TransportError> {
        let message = ZBytes::from(message);
        for (slot, p) in self.publishers.iter().enumerate() {
            if to.is_some_and(|to| !to[slot]) {
                continue;
            }
            p.put(message.clone()).wait().map_err(|e| {
                TransportError::Failed(format!(
                    "zenoh put to agent {} failed: {e}",
                    self.neighbors[slot]
                ))
            })?;
        }
        Ok(())
    }

    /// Lays out header then payload and puts them to the slots `to` marks.
    fn publish<E>(
        &mut self,
        mut header: MessageHeader,
        len: usize,
        to: Option<&[bool]>,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError> {
        let mut msg = vec![0u8; HEADER_LEN + len];
        if let Err(e) = fill(&mut msg[HEADER_LEN..]) {
            return Ok(Err(e));
        }
        header.send_time_ns = clock::now_ns();
        msg[..HEADER_LEN].copy_from_slice(&header.to_bytes());
        self.put(msg, to)?;
        Ok(Ok(()))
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
            if self.stop.requested() {
                return Err(TransportError::Stopped);
            }
            if start.elapsed() > timeout {
                let missing: Vec<usize> = self.inbox.with(|s| {
                    s.iter()
                        .zip(&self.neighbors)
                        .filter(|(s, _)| !s.seen)
                        .map(|(_, &j)| j)
                        .collect()
                });
                return Err(TransportError::Failed(format!(
                    "agent {}: start-up barrier timed out after {timeout:?}: no zenoh session of agent(s) {missing:?}",
                    self.id
                )));
            }
            poll_in(&[self.wake_fd()], Duration::from_millis(50))?;
        }
    }

    fn send<E>(
        &mut self,
        header: MessageHeader,
        len: usize,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError> {
        self.publish(header, len, None, fill)
    }

    fn send_to<E>(
        &mut self,
        header: MessageHeader,
        len: usize,
        to: &[bool],
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError> {
        self.publish(header, len, Some(to), fill)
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
                None if s.overflow => Err(TransportError::Failed(format!(
                    "agent {peer} sent more than {} messages ahead of the round",
                    self.inbox.cap
                ))),
                None if s.gone => Err(TransportError::Failed(format!(
                    "agent {peer}'s zenoh session closed (it exited, or its host is unreachable)"
                ))),
                None => Ok(None),
            }
        })?;
        let Some(m) = next else { return Ok(None) };
        let bytes = m.to_bytes();
        if bytes.len() < HEADER_LEN {
            return Err(TransportError::Failed(format!(
                "agent {peer} sent a message of {} bytes, shorter than a header",
                bytes.len()
            )));
        }
        let h = MessageHeader::from_bytes(&bytes[..HEADER_LEN])
            .map_err(|e| TransportError::refused(format!("agent {peer}"), e))?;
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
            return Err(TransportError::refused("poll failed", e));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::zenoh_session::free_ports;
    use super::*;
    use shared::compress::{CodecId, WireFloat};
    use std::net::{IpAddr, Ipv4Addr};

    const LOOPBACK: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

    /// The next message of `slot` within `limit`, as (round, recipient).
    fn next(t: &mut ZenohTransport, slot: usize, limit: Duration) -> Option<(u64, Option<u32>)> {
        let end = Instant::now() + limit;
        loop {
            if let Some(m) = t.receive(slot, |h, _| (h.round, h.recipient())).unwrap() {
                return Some(m);
            }
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            t.wait(&[false], left).unwrap();
        }
    }

    #[test]
    fn a_message_for_one_neighbour_reaches_it_alone() {
        // a star: agent 0 with neighbours 1 and 2, who dial it
        let port = free_ports(LOOPBACK, 1).unwrap()[0];
        let hub = zenoh_session::tcp_endpoint(LOOPBACK, port);
        let prefix = format!("zenohpeer{}_", std::process::id());
        let o = zenoh_session::Options::receiving(1024);
        let s0 = zenoh_session::open(std::slice::from_ref(&hub), &[], &o).unwrap();
        let s1 = zenoh_session::open(&[], std::slice::from_ref(&hub), &o).unwrap();
        let s2 = zenoh_session::open(&[], std::slice::from_ref(&hub), &o).unwrap();
        let stop = Stop::new();
        let mut t0 = ZenohTransport::open(&s0, &prefix, 0, &[1, 2], 0, &stop).unwrap();
        let mut t1 = ZenohTransport::open(&s1, &prefix, 1, &[0], 0, &stop).unwrap();
        let mut t2 = ZenohTransport::open(&s2, &prefix, 2, &[0], 0, &stop).unwrap();
        let limit = Duration::from_secs(20);
        for t in [&mut t0, &mut t1, &mut t2] {
            t.connect(limit).unwrap();
        }
        let h = |round| MessageHeader::new(0, 0, round, CodecId::Identity, WireFloat::F32, 4, 0);
        let fill = |b: &mut [u8]| -> Result<(), ()> {
            b.fill(7);
            Ok(())
        };
        // round 0 for agent 1 alone, round 1 for both
        t0.send_to(h(0).to_one(1), 4, &[true, false], fill)
            .unwrap()
            .unwrap();
        t0.send(h(1), 4, fill).unwrap().unwrap();
        assert_eq!(next(&mut t1, 0, limit), Some((0, Some(1))));
        assert_eq!(next(&mut t1, 0, limit), Some((1, None)));
        // agent 2's first message is the shared one: round 0 never came
        assert_eq!(next(&mut t2, 0, limit), Some((1, None)));
        assert_eq!(next(&mut t2, 0, Duration::from_millis(200)), None);
        drop((t0, t1, t2));
        for s in [s0, s1, s2] {
            zenoh_session::close(s);
        }
    }
}
