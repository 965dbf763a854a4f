#![no_main]
//! Fuzz target `decode_qsgd`: see `cpsgd_fuzz::decode_qsgd` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::decode_qsgd(data));
