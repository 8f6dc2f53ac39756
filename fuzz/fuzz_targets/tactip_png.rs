//! cargo-fuzz entry of the `tactip_png` target; the target itself is `fuzz/targets/tactip_png.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/tactip_png.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
