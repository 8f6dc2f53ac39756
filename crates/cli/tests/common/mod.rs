//! Helpers shared by the CLI integration tests that run the `activetouch` binary in a directory.
#![allow(dead_code)] // each test binary uses its own subset of these helpers

use std::path::Path;
use std::process::{Command, Output};

/// Runs `activetouch args…` in `dir`.
pub fn activetouch(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// Runs `activetouch args…` in `dir` and asserts that it succeeded.
pub fn ok(dir: &Path, args: &[&str]) -> Output {
    let out = activetouch(dir, args);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `activetouch args…` in `dir` and asserts that it failed with an error mentioning
/// `needle` (and not a panic).
pub fn fails(dir: &Path, args: &[&str], needle: &str) -> Output {
    let out = activetouch(dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should have failed");
    assert!(
        err.contains(needle),
        "{args:?}: {err:?} should mention {needle:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
    out
}

/// Writes `train.npz` (seed 1) and `test.npz` (seed 2): simulated iCub edge datasets with 12
/// angles, small enough for a test.
pub fn simulate_icub_datasets(dir: &Path) {
    for (split, seed) in [("train", "1"), ("test", "2")] {
        ok(
            dir,
            &[
                "simulate",
                "dataset",
                "--sensor",
                "icub-edge",
                "--split",
                split,
                "--seed",
                seed,
                "--angles",
                "12",
                "--out",
                &format!("{split}.npz"),
            ],
        );
    }
}
