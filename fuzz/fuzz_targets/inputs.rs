#![no_main]
//! `hobtwin::fuzzing::inputs` under libFuzzer.
libfuzzer_sys::fuzz_target!(|data: &[u8]| hobtwin::fuzzing::inputs(data));
