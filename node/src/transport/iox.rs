//! The iceoryx2 transport: each agent publishes its messages as zero-copy
//! samples on its own outbox service, which every neighbour subscribes to,
//! and wakes them through their inbox event services. Receivers block in a
//! WaitSet, spin, or spin then block.

use super::names;
use super::park::ParkFlag;
use super::{Transport, TransportError};
use crate::clock;
use crate::stop::Stop;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use shared::graph::Graph;
use shared::wire::MessageHeader;
use std::time::{Duration, Instant};

/// [`MessageHeader`] as the sample's user header: the same `#[repr(C)]`
/// layout, field for field.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("cpsgd::MessageHeader")]
#[repr(C)]
pub struct IoxHeader {
    magic: u32,
    version: u16,
    codec: u16,
    sender: u32,
    experiment: u32,
    round: u64,
    send_time_ns: u64,
    payload_len: u32,
    flags: u32,
}

const _: () = assert!(std::mem::size_of::<IoxHeader>() == std::mem::size_of::<MessageHeader>());

impl From<MessageHeader> for IoxHeader {
    fn from(h: MessageHeader) -> Self {
        Self {
            magic: h.magic,
            version: h.version,
            codec: h.codec,
            sender: h.sender,
            experiment: h.experiment,
            round: h.round,
            send_time_ns: h.send_time_ns,
            payload_len: h.payload_len,
            flags: h.flags,
        }
    }
}

impl From<IoxHeader> for MessageHeader {
    fn from(h: IoxHeader) -> Self {
        Self {
            magic: h.magic,
            version: h.version,
            codec: h.codec,
            sender: h.sender,
            experiment: h.experiment,
            round: h.round,
            send_time_ns: h.send_time_ns,
            payload_len: h.payload_len,
            flags: h.flags,
        }
    }
}

/// The iceoryx2 config of a run: the defaults, with the run's own prefix.
pub fn config(prefix: &str) -> Result<Config, TransportError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| TransportError::refused("invalid prefix", e))?;
    Ok(cfg)
}

/// The config of the orchestrator's node: as [`config`], without
/// iceoryx2's own removal of dead nodes. The orchestrator removes a run's
/// files itself, once and under a lock (`cleanup::remove_run`); iceoryx2's
/// removal, run when its node or ports are created or dropped, creates a
/// node of its own and would race a second signal's exit.
pub fn orchestrator_config(prefix: &str) -> Result<Config, TransportError> {
    let mut cfg = config(prefix)?;
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    Ok(cfg)
}

/// The run's iceoryx2 config as a TOML file's text, for `iox2` and other
/// iceoryx2 tools (everything default but the prefix).
pub fn config_toml(prefix: &str) -> Result<String, TransportError> {
    toml::to_string(&config(prefix)?).map_err(|e| TransportError::refused("iceoryx2 config", e))
}

/// The prefix an iceoryx2 config file sets, read the way iceoryx2 reads it.
pub fn config_file_prefix(path: &std::path::Path) -> Result<String, TransportError> {
    let p = iceoryx2::prelude::FilePath::new(path.as_os_str().as_encoded_bytes())
        .map_err(|e| TransportError::refused("config path", e))?;
    let cfg =
        Config::from_file(&p).map_err(|e| TransportError::refused("iceoryx2 config file", e))?;
    Ok(cfg.global.prefix.to_string())
}

/// An iceoryx2 node of this crate's service type.
pub type IoxNode = Node<ipc::Service>;

/// A subscriber of an outbox.
pub type OutboxSubscriber = iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], IoxHeader>;

/// An outside subscriber of agent `i`'s outbox, as `iox2 service
/// subscribe` would be one; `None` until the outbox exists.
pub fn observe(node: &IoxNode, i: usize) -> Option<OutboxSubscriber> {
    let svc = node
        .service_builder(&ServiceName::new(&names::outbox(i)).ok()?)
        .publish_subscribe::<[u8]>()
        .user_header::<IoxHeader>()
        .open()
        .ok()?;
    svc.subscriber_builder().create().ok()
}

/// An iceoryx2 node of a run.
pub fn node(cfg: &Config, name: &str) -> Result<Node<ipc::Service>, TransportError> {
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| TransportError::refused("node name", e))?)
        .config(cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| TransportError::refused("cannot create the iceoryx2 node", e))
}

/// Retries a full receiver buffer until `stop` is requested; with the
/// protocol's bounds a full buffer only means a slow reader.
pub fn backpressure(
    stop: &Stop,
) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send + Sync + 'static {
    let stop = stop.clone();
    move |_: &BackpressureInfo| {
        if stop.requested() {
            BackpressureAction::DiscardDataAndFail
        } else {
            std::thread::sleep(Duration::from_micros(20));
            BackpressureAction::Retry
        }
    }
}

type Outbox =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], IoxHeader>;
type Wake = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn outbox_service(
    node: &Node<ipc::Service>,
    graph: &Graph,
    i: usize,
    buffer: usize,
) -> Result<Outbox, TransportError> {
    let deg = graph.degree(i);
    node.service_builder(
        &ServiceName::new(&names::outbox(i))
            .map_err(|e| TransportError::refused("service name", e))?,
    )
    .publish_subscribe::<[u8]>()
    .user_header::<IoxHeader>()
    .max_publishers(1)
    .max_subscribers(deg + names::OBSERVERS)
    .max_nodes(deg + 1 + names::OBSERVERS)
    .subscriber_max_buffer_size(buffer)
    .subscriber_max_borrowed_samples(2)
    .history_size(0)
    // Safe overflow is what lets an observer that stops reading never
    // stall the publisher (it loses its own oldest samples instead). A
    // neighbour never overflows: on a fixed graph it holds at most rounds
    // k and k+1 of OUTBOX_BUFFER = 4 (on a changing one, see
    // names::CHANGING_ROUNDS), and a message lost anyway would fail the
    // round check of the next one, never go unnoticed.
    .enable_safe_overflow(true)
    .open_or_create()
    .map_err(|e| TransportError::refused(format!("cannot open the outbox of agent {i}"), e))
}

fn wake_service(
    node: &Node<ipc::Service>,
    graph: &Graph,
    i: usize,
) -> Result<Wake, TransportError> {
    let deg = graph.degree(i);
    node.service_builder(
        &ServiceName::new(&names::inbox_event(i))
            .map_err(|e| TransportError::refused("service name", e))?,
    )
    .event()
    .max_notifiers(deg)
    .max_listeners(1)
    .max_nodes(deg + 1)
    .open_or_create()
    .map_err(|e| TransportError::refused(format!("cannot open the wake-up event of agent {i}"), e))
}

/// How a receiver waits for its neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block in the WaitSet.
    Block,
    /// Poll, yielding the core between polls.
    Spin,
    /// Poll for a while, then block.
    SpinThenBlock(Duration),
}

/// Every iceoryx2 port of one agent. Lives as long as the agent process.
pub struct IoxPorts {
    id: usize,
    neighbors: Vec<usize>,
    outbox: Outbox,
    wake_own: Wake,
    wake_nb: Vec<Wake>,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], IoxHeader>,
    subscribers: Vec<iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], IoxHeader>>,
    notifiers: Vec<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    waitset: WaitSet<ipc::Service>,
    /// This agent's parked flag, raised while it blocks.
    park_own: ParkFlag,
    /// Each neighbour's: a sender notifies only a parked neighbour.
    park_nb: Vec<ParkFlag>,
    /// The agent's stop token: the start-up barrier gives up on it.
    stop: Stop,
}

impl std::fmt::Debug for IoxPorts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxPorts")
            .field("id", &self.id)
            .field("neighbors", &self.neighbors)
            .finish()
    }
}

impl IoxPorts {
    /// Opens agent `id`'s outbox (for messages of at most `max_payload`
    /// bytes; subscribers hold `buffer` of them, [`names::outbox_buffer`]),
    /// its subscriptions to the neighbours in `local` (those on this host:
    /// all of them, unless some are reached another way), and the wake-ups.
    /// Services are sized by the graph, so every process asks for the same.
    /// Waits (the barrier, a full buffer) give up on `stop`.
    pub fn open(
        node: &Node<ipc::Service>,
        graph: &Graph,
        id: usize,
        local: &[usize],
        max_payload: usize,
        buffer: usize,
        stop: &Stop,
    ) -> Result<Self, TransportError> {
        let neighbors = local.to_vec();
        let outbox = outbox_service(node, graph, id, buffer)?;
        let publisher = outbox
            .publisher_builder()
            .initial_max_slice_len(max_payload.max(1))
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(backpressure(stop))
            .create()
            .map_err(|e| TransportError::refused("cannot create the publisher", e))?;
        let wake_own = wake_service(node, graph, id)?;
        let listener = wake_own
            .listener_builder()
            .create()
            .map_err(|e| TransportError::refused("cannot create the listener", e))?;
        let mut subscribers = Vec::with_capacity(neighbors.len());
        let mut notifiers = Vec::with_capacity(neighbors.len());
        let mut wake_nb = Vec::with_capacity(neighbors.len());
        for &j in &neighbors {
            let svc = outbox_service(node, graph, j, buffer)?;
            subscribers.push(
                svc.subscriber_builder()
                    .buffer_size(buffer)
                    .create()
                    .map_err(|e| {
                        TransportError::refused(format!("cannot subscribe to agent {j}"), e)
                    })?,
            );
            let w = wake_service(node, graph, j)?;
            notifiers.push(w.notifier_builder().create().map_err(|e| {
                TransportError::refused(format!("cannot create a notifier to agent {j}"), e)
            })?);
            wake_nb.push(w);
        }
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| TransportError::refused("cannot create the WaitSet", e))?;
        let prefix = node.config().global.prefix.to_string();
        let park_own = ParkFlag::open(&prefix, id, true)?;
        let park_nb = neighbors
            .iter()
            .map(|&j| ParkFlag::open(&prefix, j, false))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            id,
            neighbors,
            outbox,
            wake_own,
            wake_nb,
            publisher,
            subscribers,
            notifiers,
            listener,
            waitset,
            park_own,
            park_nb,
            stop: stop.clone(),
        })
    }

    /// The transport over these ports.
    pub fn transport(
        &self,
        wait: WaitStrategy,
        yield_core: bool,
    ) -> Result<IoxTransport<'_>, TransportError> {
        let guard = self
            .waitset
            .attach_notification(&self.listener)
            .map_err(|e| TransportError::refused("cannot attach the listener to the WaitSet", e))?;
        let max = match wait {
            WaitStrategy::SpinThenBlock(m) => m,
            _ => Duration::ZERO,
        };
        Ok(IoxTransport {
            ports: self,
            _guard: guard,
            wait,
            spin: AdaptiveSpin::new(max, yield_core),
        })
    }
}

/// [`Transport`] over an agent's [`IoxPorts`].
pub struct IoxTransport<'a> {
    ports: &'a IoxPorts,
    _guard: WaitSetGuard<'a, 'a, ipc::Service>,
    wait: WaitStrategy,
    spin: AdaptiveSpin,
}

/// The spin budget of spin-then-block, adapted to what spinning buys: the
/// full budget while messages keep arriving during the spin; after 32
/// spins in a row that ended in blocking anyway (heavy computation, or
/// agents outnumbering cores so the sender cannot run while we spin) it
/// blocks at once for the next 1024 waits, then tries spinning again. When
/// agents outnumber cores a spinning agent yields its core.
#[derive(Debug, Clone, Copy)]
pub struct AdaptiveSpin {
    budget: Duration,
    misses: u32,
    off_for: u32,
    yield_core: bool,
}

impl AdaptiveSpin {
    const MISSES_TO_STOP: u32 = 32;
    const WAITS_OFF: u32 = 1024;

    /// Starts spinning up to `max`; `yield_core` when agents outnumber cores.
    pub fn new(max: Duration, yield_core: bool) -> Self {
        Self {
            budget: max,
            misses: 0,
            off_for: 0,
            yield_core,
        }
    }

    /// The budget of the next wait.
    fn next(&mut self, max: Duration) -> Duration {
        if self.off_for > 0 {
            self.off_for -= 1;
            if self.off_for == 0 {
                self.budget = max;
                self.misses = 0;
            }
        }
        self.budget
    }

    fn hit(&mut self) {
        self.misses = 0;
    }

    fn miss(&mut self) {
        if self.budget.is_zero() {
            return;
        }
        self.misses += 1;
        if self.misses >= Self::MISSES_TO_STOP {
            self.budget = Duration::ZERO;
            self.off_for = Self::WAITS_OFF;
        }
    }
}

impl std::fmt::Debug for IoxTransport<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxTransport")
            .field("ports", self.ports)
            .field("wait", &self.wait)
            .finish()
    }
}

impl IoxTransport<'_> {
    fn block(&self, have: &[bool], timeout: Duration) -> Result<(), TransportError> {
        let p = self.ports;
        // Drain, check, block: iceoryx2 coalesces notifications, and one
        // left pending without a datagram would silence every later one.
        // After the drain any new notification wakes the WaitSet, and a
        // sample that came before it is seen by the check.
        // A sender notifies only a parked agent: raise the flag, then
        // check again (see park.rs for why one of the two always sees
        // the other).
        let _ = p.listener.try_wait(|_| {});
        self.park();
        if self.any_pending(have) {
            self.unpark();
            return Ok(());
        }
        let waited = p
            .waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, timeout);
        self.unpark();
        waited.map_err(|e| TransportError::refused("WaitSet wait failed", e))?;
        Ok(())
    }

    /// Before blocking outside this transport (the `auto` transport polls
    /// its wake descriptor): senders notify this agent from now on.
    pub fn park(&self) {
        self.ports.park_own.raise();
    }

    /// After such a block.
    pub fn unpark(&self) {
        self.ports.park_own.lower();
    }

    /// The descriptor that becomes readable when a neighbour notifies.
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    pub fn wake_fd(&self) -> i32 {
        // SAFETY: the descriptor is only polled, never closed or moved; the
        // listener owns it for as long as these ports live.
        unsafe { self.ports.listener.file_descriptor().native_handle() }
    }

    /// Consumes pending wake-ups (before checking for samples).
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    pub fn drain_wake(&self) {
        let _ = self.ports.listener.try_wait(|_| {});
    }

    /// Whether a neighbour we still wait for has a sample queued.
    pub fn any_pending(&self, have: &[bool]) -> bool {
        self.ports
            .subscribers
            .iter()
            .zip(have)
            .any(|(s, &h)| !h && s.has_samples().unwrap_or(true))
    }
}

impl Transport for IoxTransport<'_> {
    fn connect(&mut self, timeout: Duration) -> Result<(), TransportError> {
        let p = self.ports;
        let deg = p.neighbors.len();
        let start = Instant::now();
        loop {
            let subs = p.outbox.dynamic_config().number_of_subscribers();
            let listeners_ready = p
                .wake_nb
                .iter()
                .all(|w| w.dynamic_config().number_of_listeners() >= 1);
            let pubs_ready = p.neighbors.iter().enumerate().all(|(slot, _)| {
                // our subscription sees the neighbour's publisher
                p.subscribers[slot].has_samples().is_ok()
            });
            if subs >= deg && listeners_ready && pubs_ready {
                let _ = p.publisher.update_connections();
                return Ok(());
            }
            if p.stop.requested() {
                return Err(TransportError::Stopped);
            }
            if start.elapsed() > timeout {
                let _ = p.wake_own.dynamic_config().number_of_notifiers();
                return Err(TransportError::Failed(format!(
                    "agent {}: start-up barrier timed out after {:?}: {subs} of {deg} neighbours subscribed, wake-ups ready: {listeners_ready}",
                    p.id, timeout
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn send<E>(
        &mut self,
        mut header: MessageHeader,
        len: usize,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<(), E>, TransportError> {
        let p = self.ports;
        let mut sample = p
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| TransportError::refused("cannot loan a sample", e))?;
        let raw = sample.payload_mut();
        // SAFETY: the slice is `len` bytes of a shared-memory mapping, which
        // the OS always hands out initialized; `fill` writes every byte of
        // it (each codec writes its exact payload length) and reads none.
        let bytes = unsafe { &mut *(raw as *mut [std::mem::MaybeUninit<u8>] as *mut [u8]) };
        if let Err(e) = fill(bytes) {
            return Ok(Err(e));
        }
        // SAFETY: every byte was written by `fill` above.
        let mut sample = unsafe { sample.assume_init() };
        header.send_time_ns = clock::now_ns();
        *sample.user_header_mut() = header.into();
        sample
            .send()
            .map_err(|e| TransportError::refused("cannot send", e))?;
        if self.wait != WaitStrategy::Spin {
            // only a parked neighbour needs the system call of a wake-up
            for (n, parked) in p.notifiers.iter().zip(&p.park_nb) {
                if parked.is_raised() {
                    n.notify()
                        .map_err(|e| TransportError::refused("cannot wake a neighbour", e))?;
                }
            }
        }
        Ok(Ok(()))
    }

    fn receive<R>(
        &mut self,
        slot: usize,
        f: impl FnOnce(MessageHeader, &[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        let sample = self.ports.subscribers[slot]
            .receive()
            .map_err(|e| TransportError::refused("cannot receive", e))?;
        Ok(sample.map(|s| f((*s.user_header()).into(), s.payload())))
    }

    fn wait(&mut self, have: &[bool], timeout: Duration) -> Result<(), TransportError> {
        match self.wait {
            WaitStrategy::Block => self.block(have, timeout),
            WaitStrategy::Spin => {
                std::thread::yield_now();
                Ok(())
            }
            WaitStrategy::SpinThenBlock(max) => {
                let start = Instant::now();
                let budget = self.spin.next(max).min(timeout);
                while start.elapsed() < budget {
                    if self.any_pending(have) {
                        self.spin.hit();
                        return Ok(());
                    }
                    if self.spin.yield_core {
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
                }
                self.spin.miss();
                self.block(have, timeout.saturating_sub(start.elapsed()))
            }
        }
    }
}
