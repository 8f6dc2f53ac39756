//! cargo-fuzz entry of the `egm_robot` target; the target itself is `fuzz/targets/egm_robot.rs`, which the
//! stable replay tests run too.
#![no_main]

#[path = "../targets/egm_robot.rs"]
mod target;

libfuzzer_sys::fuzz_target!(|data: &[u8]| target::run(data));
