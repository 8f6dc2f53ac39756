//! cargo-fuzz entry of the `npy` target; the target itself is `fuzz/targets/npy.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/npy.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
