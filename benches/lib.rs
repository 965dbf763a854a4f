//! Criterion benches of cpsgd's hot paths live in `benches/`.
