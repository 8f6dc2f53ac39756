//! Independent readers: Python `mcap` + `mcap-ros2-support` and `rosbags` decode every message
//! of a recorded follow and find the taps, poses and decisions of its JSON log
//! (`tests/read_recording.py`), and rosbags' REP-2011 type hashes are the crate's
//! (`tests/type_hashes.py`). The interpreter is `ACTIVETOUCH_ROS_PYTHON` (default `python3`);
//! without the packages the test is skipped with the reason printed, unless
//! `ACTIVETOUCH_REQUIRE_ROS_PY=1` (as `.ci/run` sets it).

mod common;

use std::path::Path;
use std::process::Command;

fn python() -> Option<String> {
    let python = std::env::var("ACTIVETOUCH_ROS_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&python)
        .args(["-c", "import mcap, mcap_ros2, rosbags"])
        .output();
    let required = std::env::var("ACTIVETOUCH_REQUIRE_ROS_PY").is_ok_and(|v| v == "1");
    match probe {
        Ok(out) if out.status.success() => Some(python),
        Ok(out) => {
            let why = String::from_utf8_lossy(&out.stderr).trim().to_string();
            assert!(
                !required,
                "ACTIVETOUCH_REQUIRE_ROS_PY=1 but {python}: {why}"
            );
            eprintln!("skipped: {python} has no mcap / mcap-ros2-support / rosbags ({why})");
            None
        }
        Err(e) => {
            assert!(
                !required,
                "ACTIVETOUCH_REQUIRE_ROS_PY=1 but {python} does not run: {e}"
            );
            eprintln!("skipped: {python} does not run ({e})");
            None
        }
    }
}

fn check(python: &str, mcap: &Path, log: &Path) -> std::process::Output {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_recording.py");
    Command::new(python)
        .arg(script)
        .arg(mcap)
        .arg(log)
        .output()
        .unwrap()
}

#[test]
fn python_mcap_and_rosbags_read_every_message_and_find_the_log() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("run.mcap");
    let json = dir.path().join("run.json");
    let (run, log) = common::follow_disk(Some(&mcap), None);
    std::fs::write(&json, serde_json::to_string_pretty(&log).unwrap()).unwrap();

    let out = check(&python, &mcap, &json);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for reader in ["mcap", "rosbags"] {
        let s = &summary[reader];
        assert_eq!(s["steps"], run.steps.len(), "{reader}");
        assert_eq!(s["decisions"], run.decisions.len(), "{reader}");
        assert_eq!(s["measured_poses"], run.steps.len(), "{reader}");
        assert_eq!(s["taps"], run.steps.len(), "{reader}");
        assert_eq!(s["beliefs"], run.steps.len(), "{reader}");
    }
    println!("{stdout}");

    // The check can fail: a log whose decision differs from the recording is refused.
    let mut tampered = log.clone();
    tampered["decisions"][0]["angle_deg"] =
        serde_json::json!(log["decisions"][0]["angle_deg"].as_f64().unwrap() + 5.0);
    std::fs::write(&json, serde_json::to_string(&tampered).unwrap()).unwrap();
    let out = check(&python, &mcap, &json);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("decision"));
}

#[test]
fn type_hashes_are_the_ones_rosbags_computes() {
    use activetouch_ros::msg::*;
    use activetouch_ros::type_hash::rihs01;
    let Some(python) = python() else { return };
    let definitions = [
        Time::DEFINITION,
        Header::DEFINITION,
        Point::DEFINITION,
        Point32::DEFINITION,
        Vector3::DEFINITION,
        Quaternion::DEFINITION,
        Pose::DEFINITION,
        PoseStamped::DEFINITION,
        PolygonStamped::DEFINITION,
        Image::DEFINITION,
        TrueEdge::DEFINITION,
        Tap::DEFINITION,
        FollowStep::DEFINITION,
        Decision::DEFINITION,
        Belief::DEFINITION,
        TrajectoryStep::DEFINITION,
        RunStatus::DEFINITION,
    ];
    let hashes: serde_json::Map<String, serde_json::Value> = definitions
        .iter()
        .map(|d| (d.name.to_string(), rihs01(d).unwrap().into()))
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hashes.json");
    std::fs::write(&file, serde_json::Value::Object(hashes).to_string()).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(&python)
        .arg(root.join("tests/type_hashes.py"))
        .arg(&file)
        .arg(root.join("../../ros/activetouch_msgs/msg"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        stdout.lines().filter(|l| l.starts_with("ok ")).count(),
        definitions.len()
    );
}
