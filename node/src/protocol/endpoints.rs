//! The TCP endpoints of a run's zenoh sessions: free ports of this host,
//! `tcp/<ip>:<port>`, and this host's address towards another.

pub use crate::transport::zenoh_session::{free_ports, route_source, tcp_endpoint};
