//! cargo-fuzz entry of the `journal` target; the target itself is `fuzz/targets/journal.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/journal.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
