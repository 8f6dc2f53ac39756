//! cargo-fuzz entry of the `rapid_reply` target; the target itself is `fuzz/targets/rapid_reply.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/rapid_reply.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
