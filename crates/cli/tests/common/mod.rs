//! Helpers shared by the CLI integration tests that run the `activetouch` binary in a directory.
#![allow(dead_code)] // each test binary uses its own subset of these helpers

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Output, Stdio};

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

/// The `activetouch` binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_activetouch")
}

/// A free local UDP port (bound, read and released).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A free local TCP port (bound, read and released).
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A long-running child (`abb serve`, `node …`), killed and reaped when dropped — also when a
/// test fails part-way.
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `command` with its stdout piped and returns once it has printed its ready line (the
/// JSON the long-running commands print once bound). A line that is not JSON fails the test
/// with `what`, the line and — when the caller piped it — the child's stderr.
pub fn spawn_ready(mut command: Command, what: &str) -> (KillOnDrop, Value) {
    let mut child = command.stdout(Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let mut child = KillOnDrop(child);
    match serde_json::from_str(&line) {
        Ok(ready) => (child, ready),
        Err(e) => {
            let _ = child.0.kill();
            let mut err = String::new();
            if let Some(mut stderr) = child.0.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut stderr, &mut err);
            }
            panic!("{what}: no ready line ({e}): {line:?} {err}")
        }
    }
}

/// Starts `command` (stdout discarded, stderr piped) and returns it, with the rest of its
/// stderr, once it has logged a line containing `needle` (e.g. `"tap 1 at"` from `follow` with
/// `--log activetouch_control=info`). Ending before that fails the test with what it logged.
// The child is handed to the caller, which waits for it.
#[allow(clippy::zombie_processes)]
pub fn spawn_until_logged(mut command: Command, needle: &str) -> (Child, BufReader<ChildStderr>) {
    let mut child = command
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap_or(0) == 0 {
            let _ = child.wait();
            panic!("{command:?} ended before logging {needle:?}: {seen}");
        }
        seen.push_str(&line);
        if line.contains(needle) {
            return (child, stderr);
        }
    }
}
