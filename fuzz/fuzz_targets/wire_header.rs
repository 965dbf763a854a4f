#![no_main]
//! Fuzz target `wire_header`: see `cpsgd_fuzz::wire_header` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::wire_header(data));
