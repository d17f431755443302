//! cargo fuzz run vary: see `harness::vary` for what each input goes through.
#![no_main]

#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::vary(data));
