#![no_main]
//! Fuzz target `decode_b_bit`: see `cpsgd_fuzz::decode_b_bit` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::decode_b_bit(data));
