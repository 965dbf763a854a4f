#![no_main]
//! Fuzz target `telemetry`: see `cpsgd_fuzz::telemetry` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::telemetry(data));
