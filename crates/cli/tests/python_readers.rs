//! Independent readers of the MCAP that `activetouch follow --record` writes: Python `mcap` +
//! `mcap-ros2-support` and `rosbags` decode every message and find the taps, poses and
//! decisions of the JSON log the same command wrote (`crates/ros/tests/read_recording.py`).
//! The interpreter is `ACTIVETOUCH_ROS_PYTHON` (default `python3`); without the packages the
//! test is skipped with the reason printed, unless `ACTIVETOUCH_REQUIRE_ROS_PY=1` (as `.ci/run`
//! sets it).

mod common;

use std::path::Path;
use std::process::Command;

fn python() -> Option<String> {
    let python = std::env::var("ACTIVETOUCH_ROS_PYTHON").unwrap_or_else(|_| "python3".into());
    let required = std::env::var("ACTIVETOUCH_REQUIRE_ROS_PY").is_ok_and(|v| v == "1");
    let probe = Command::new(&python)
        .args(["-c", "import mcap, mcap_ros2, rosbags"])
        .output();
    let why = match probe {
        Ok(out) if out.status.success() => return Some(python),
        Ok(out) => String::from_utf8_lossy(&out.stderr).trim().to_string(),
        Err(e) => e.to_string(),
    };
    assert!(
        !required,
        "ACTIVETOUCH_REQUIRE_ROS_PY=1 but {python}: {why}"
    );
    eprintln!("skipped: {python} has no mcap / mcap-ros2-support / rosbags ({why})");
    None
}

#[test]
fn python_readers_decode_the_recording_of_follow_record_and_find_its_log() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::ok(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--out",
            "run.json",
            "--record",
            "run.mcap",
        ],
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../ros/tests/read_recording.py");
    let check = |log: &Path| {
        Command::new(&python)
            .arg(&script)
            .arg(d.join("run.mcap"))
            .arg(log)
            .output()
            .unwrap()
    };
    let out = check(&d.join("run.json"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("run.json")).unwrap()).unwrap();
    let n_steps = log["steps"].as_array().unwrap().len();
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for reader in ["mcap", "rosbags"] {
        let s = &summary[reader];
        assert_eq!(s["steps"], n_steps, "{reader}");
        assert_eq!(s["taps"], n_steps, "{reader}");
        assert_eq!(s["measured_poses"], n_steps, "{reader}");
        assert_eq!(s["beliefs"], n_steps, "{reader}");
        assert_eq!(
            s["decisions"],
            log["decisions"].as_array().unwrap().len(),
            "{reader}"
        );
        assert_eq!(s["status"], "closed", "{reader}");
    }
    // The check can fail: a log whose step was taken elsewhere is refused.
    let mut moved = log.clone();
    moved["steps"][3]["sensor_mm"][0] =
        (log["steps"][3]["sensor_mm"][0].as_f64().unwrap() + 1.0).into();
    std::fs::write(d.join("moved.json"), moved.to_string()).unwrap();
    let out = check(&d.join("moved.json"));
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("mismatch"));
}
