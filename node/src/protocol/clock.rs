//! The orchestrator's end of the clock exchange with an agent on another
//! host: request/response pairs over the run's session, from which
//! `shared::clock_offset::estimate` takes the offset.

pub use crate::transport::clock_zenoh::exchanges;
