//! cargo-fuzz entry of the `ply` target; the target itself is `fuzz/targets/ply.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/ply.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
