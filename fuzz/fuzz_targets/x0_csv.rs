#![no_main]
//! Fuzz target `x0_csv`: see `cpsgd_fuzz::x0_csv` for the input layout and
//! what it asserts.

libfuzzer_sys::fuzz_target!(|data: &[u8]| cpsgd_fuzz::x0_csv(data));
