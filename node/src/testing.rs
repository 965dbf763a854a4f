//! What tests outside this crate drive directly, exposed on purpose and
//! nothing more: one agent's real round loop over a real transport in
//! the calling thread (the allocation test), and zenoh sessions as a run
//! opens them (the access-control tests).

use crate::control::Control;
use crate::transport::iox::{self, IoxPorts};
use crate::transport::names;
use crate::transport::uds::UdsTransport;

pub use crate::error::NodeError;
pub use crate::telemetry::TelemetrySink;
pub use crate::transport::iox::WaitStrategy;

/// Runs every experiment of `plan` as agent `id` of run `prefix` over
/// iceoryx2, waiting as `wait` says, its telemetry into `sink`; the
/// neighbours run in other threads or processes.
pub fn round_loop_over_iceoryx2(
    plan: &shared::config::Plan,
    id: usize,
    prefix: &str,
    wait: WaitStrategy,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let control = Control::new();
    let node = iox::node(&iox::config(prefix)?, &format!("agent{id}"))?;
    let payload = crate::agent_main::max_payload(plan, None)?;
    let ports = IoxPorts::open(
        &node,
        &plan.graph,
        id,
        plan.graph.neighbors(id),
        payload,
        names::outbox_buffer(plan),
        control.stop(),
    )?;
    let mut t = ports.transport(wait, false)?;
    crate::runtime::run(plan, id, &control, &mut t, sink)
}

/// The same over Unix sockets (payloads of at most `max_payload` bytes);
/// the sockets' folder is [`uds_socket_dir`].
pub fn round_loop_over_uds(
    plan: &shared::config::Plan,
    id: usize,
    prefix: &str,
    max_payload: usize,
    sink: &mut dyn TelemetrySink,
) -> Result<(), NodeError> {
    let control = Control::new();
    let mut t = UdsTransport::open(prefix, &plan.graph, id, max_payload, control.stop())?;
    crate::runtime::run(plan, id, &control, &mut t, sink)
}

/// Where run `prefix` keeps its Unix sockets.
pub use crate::transport::uds::socket_dir as uds_socket_dir;

/// zenoh sessions as a run opens them.
#[cfg(feature = "zenoh")]
pub mod zenoh_session {
    pub use crate::transport::zenoh_session::{
        Options, close, free_ports, key, one_runtime_thread, open, publisher_options, tcp_endpoint,
    };
}
