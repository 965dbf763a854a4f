#![no_main]
//! Fuzz target `decode_rand_k`: see `cpsgd_fuzz::decode_rand_k` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::decode_rand_k(data));
