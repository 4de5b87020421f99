#![no_main]
//! `hobtwin::fuzzing::scene` under libFuzzer.
libfuzzer_sys::fuzz_target!(|data: &[u8]| hobtwin::fuzzing::scene(data));
