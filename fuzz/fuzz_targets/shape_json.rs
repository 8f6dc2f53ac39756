//! cargo-fuzz entry of the `shape_json` target; the target itself is `fuzz/targets/shape_json.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/shape_json.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
