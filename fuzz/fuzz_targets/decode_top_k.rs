#![no_main]
//! Fuzz target `decode_top_k`: see `cpsgd_fuzz::decode_top_k` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::decode_top_k(data));
