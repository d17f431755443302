//! cargo fuzz run recording: see `harness::recording` for what each input goes through.
#![no_main]

#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::recording(data));
