//! cargo-fuzz entry of the `can_frame` target; the target itself is `fuzz/targets/can_frame.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/can_frame.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
