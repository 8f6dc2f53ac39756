//! cargo-fuzz entry of the `npz` target; the target itself is `fuzz/targets/npz.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/npz.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
