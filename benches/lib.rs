//! Criterion benches of cpsgd's hot paths live in `benches/`; what they
//! share, and what a test must be able to run too, lives here.

pub mod step;
