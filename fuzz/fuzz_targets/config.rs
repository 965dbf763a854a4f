#![no_main]
//! Fuzz target `config`: see `cpsgd_fuzz::config` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::config(data));
