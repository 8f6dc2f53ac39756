//! `activetouch collect`: a collection killed with SIGKILL mid-run (or stopped with Ctrl-C) and
//! resumed yields exactly the dataset of an uninterrupted run with the same seed.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SETUP: &str = r#"
name = "resume test"
seed = 7

[robot]
kind = "sim"

[robot.safety]
min_mm = [-40, -40, -10]
max_mm = [40, 40, 30]
z_floor_mm = -8
max_step_mm = 60
max_rotation_deg = 360
max_linear_speed_mm_s = 50
max_angular_speed_deg_s = 360
allow_frame_changes = true

[sensor]
kind = "tactip-edge"

[grid]
locations = { start_mm = -10, step_mm = 2, count = 10 }
identities = { start_deg = 0, step_deg = 40, count = 9 }
repeats = 3

[tap]
approach_height_mm = 5
press_depth_mm = 3
n_samples = 25
"#;
const TOTAL: u64 = 10 * 9 * 3;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_activetouch")
}

fn write_setup(dir: &Path) -> PathBuf {
    let path = dir.join("rig.toml");
    std::fs::write(&path, SETUP).unwrap();
    path
}

fn collect(setup: &Path, out: &Path) -> Command {
    let mut c = Command::new(bin());
    c.args(["collect", "--setup"])
        .arg(setup)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Taps recorded in a journal, from its size (header + fixed-size records).
fn journal_records(out: &Path) -> u64 {
    let Ok(bytes) = std::fs::read(out.join("collection.journal")) else {
        return 0;
    };
    if bytes.len() < 12 {
        return 0;
    }
    let header = 16 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let record = 4 + 8 + 4 + 4 + 4 * 25 * 254 + 4;
    (bytes.len().saturating_sub(header) / record) as u64
}

fn run_to_end(setup: &Path, out: &Path) -> serde_json::Value {
    let output = collect(setup, out).output().unwrap();
    assert!(
        output.status.success(),
        "collect failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// Starts a collection and kills it with `signal` once some but not all taps are on disk.
fn interrupt(setup: &Path, out: &Path, signal: i32) -> u64 {
    let mut child = collect(setup, out).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let n = journal_records(out);
        if n >= 5 {
            unsafe_kill(child.id(), signal);
            break;
        }
        assert!(Instant::now() < deadline, "collection never started");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("collection ended ({status}) before it could be interrupted");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "an interrupted collection must not report success"
    );
    let n = journal_records(out);
    assert!(
        n < TOTAL,
        "the collection finished before the signal arrived"
    );
    n
}

fn unsafe_kill(pid: u32, signal: i32) {
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn killed_and_resumed_collection_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let setup = write_setup(dir.path());
    let reference = dir.path().join("reference");
    let summary = run_to_end(&setup, &reference);
    assert_eq!(summary["taps"], TOTAL);
    assert_eq!(summary["resumed_from"], 0);

    let resumed = dir.path().join("resumed");
    let done_before = interrupt(&setup, &resumed, 9);
    let summary = run_to_end(&setup, &resumed);
    assert_eq!(summary["resumed_from"].as_u64().unwrap(), done_before);
    assert_eq!(
        std::fs::read(reference.join("dataset.npz")).unwrap(),
        std::fs::read(resumed.join("dataset.npz")).unwrap(),
        "resumed dataset differs from the uninterrupted one"
    );

    let stopped = dir.path().join("ctrl-c");
    let output_before = interrupt(&setup, &stopped, 2);
    assert!(output_before >= 5);
    run_to_end(&setup, &stopped);
    assert_eq!(
        std::fs::read(reference.join("dataset.npz")).unwrap(),
        std::fs::read(stopped.join("dataset.npz")).unwrap(),
        "dataset after Ctrl-C and resume differs from the uninterrupted one"
    );
}

#[test]
fn a_journal_is_never_resumed_with_another_setup() {
    let dir = tempfile::tempdir().unwrap();
    let setup = write_setup(dir.path());
    let out = dir.path().join("out");
    interrupt(&setup, &out, 9);
    let other = dir.path().join("other.toml");
    std::fs::write(&other, SETUP.replace("seed = 7", "seed = 8")).unwrap();
    let output = collect(&other, &out).output().unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("different setup"), "{stderr}");
}

#[test]
fn bad_setups_exit_non_zero_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, SETUP.replace("repeats = 3", "repeats = 0")).unwrap();
    let output = collect(&path, &dir.path().join("out")).output().unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("grid.repeats"), "{stderr}");
}
