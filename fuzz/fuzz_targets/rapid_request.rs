//! cargo-fuzz entry of the `rapid_request` target; the target itself is `fuzz/targets/rapid_request.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/rapid_request.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
