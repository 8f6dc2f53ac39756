//! cargo-fuzz entry of the `depth_png` target; the target itself is `fuzz/targets/depth_png.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/depth_png.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
