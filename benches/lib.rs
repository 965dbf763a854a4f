//! Criterion benches of cpsgd's hot paths live in `benches/`; this library
//! holds what the benches and the reference test share: the bridge to the
//! numpy reference of CP-SGD (`numpy/cpsgd_reference.py`).

pub mod reference;
