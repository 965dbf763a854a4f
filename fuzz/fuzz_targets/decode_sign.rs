#![no_main]
//! Fuzz target `decode_sign`: see `cpsgd_fuzz::decode_sign` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::decode_sign(data));
