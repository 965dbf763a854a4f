#![no_main]
//! Fuzz target `libsvm`: see `cpsgd_fuzz::libsvm` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::libsvm(data));
