//! cargo-fuzz entry of the `setup_toml` target; the target itself is `fuzz/targets/setup_toml.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/setup_toml.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
