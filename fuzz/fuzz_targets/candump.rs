//! cargo-fuzz entry of the `candump` target; the target itself is `fuzz/targets/candump.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/candump.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
