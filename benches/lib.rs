//! Criterion benches of cpsgd's hot paths live in `benches/`; what they
//! share, and what a test must be able to run too, lives here: one round
//! step (`step`) and the bridge to the numpy reference of CP-SGD
//! (`reference`, for `numpy/cpsgd_reference.py`) with the interpreter it
//! runs on (`python`).

pub mod python;
pub mod reference;
pub mod step;
