//! One cpsgd agent as an OS process: transports, the round loop, telemetry.

pub mod agent_main;
pub mod clock;
pub mod control;
pub mod exchange;
pub mod fault;
pub mod gather;
pub mod runtime;
pub mod signals;
pub mod stats;
pub mod telemetry;
pub mod transport;
