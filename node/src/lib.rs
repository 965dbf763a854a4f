//! One cpsgd agent as an OS process: transports, the round loop,
//! telemetry. What other crates use is small: [`run_agent`] (the agent
//! program), [`protocol`] (the orchestrator's side of the protocol: its
//! frames, names, endpoints and its end of every channel), [`version`],
//! [`build`], [`signals`] (the handlers the orchestrator shares), and
//! [`testing`] (what tests drive directly). The rest is this crate's own.

mod agent_main;
pub mod build;
mod clock;
mod control;
mod error;
mod exchange;
mod fault;
mod gather;
pub mod protocol;
mod runtime;
pub mod signals;
mod stats;
mod stop;
mod telemetry;
#[doc(hidden)]
pub mod testing;
mod transport;
pub mod version;

/// The agent program with the given command line (program name first):
/// what `cpsgd-node`, and `cpsgd` started under that name, run.
pub use agent_main::main_from as run_agent;

/// Sets up this process for iceoryx2 and zenoh; call first in `main`,
/// while the process has no other thread. zenoh runs every task on one
/// thread (`transport::zenoh_session::one_runtime_thread` says why), and
/// iceoryx2 logs errors only, unless `IOX2_LOG_LEVEL` says otherwise: a
/// run removes its own shared-memory files on purpose (after a failure,
/// the orchestrator removes them while agents still hold them), and
/// iceoryx2 reports each as a warning about storage "already removed" in
/// the stderr a user reads; what goes wrong is reported by cpsgd itself.
pub fn setup_process() {
    use iceoryx2::prelude::{LogLevel, set_log_level_from_env_or};
    transport::zenoh_session::one_runtime_thread();
    set_log_level_from_env_or(LogLevel::Error);
}
