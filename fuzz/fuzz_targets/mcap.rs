#![no_main]
//! `hobtwin::fuzzing::mcap` under libFuzzer.
libfuzzer_sys::fuzz_target!(|data: &[u8]| hobtwin::fuzzing::mcap(data));
