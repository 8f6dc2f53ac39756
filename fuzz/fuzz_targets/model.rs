//! cargo-fuzz entry of the `model` target; the target itself is `fuzz/targets/model.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/model.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
