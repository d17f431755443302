//! cargo fuzz run set: see `harness::set` for what each input goes through.
#![no_main]

#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::set(data));
