//! `--record FILE` on `follow`, `manipulate` and `collect`: the MCAP recording a command writes
//! holds its JSON log (read back by `activetouch_ros::read_recording`) and, for `follow`, every
//! tap with the pose it was taken at, every commanded pose and every belief as they happened;
//! a run whose link is lost mid-run keeps a readable recording of the taps so far.

mod common;

use activetouch_control::{DecisionRecord, FollowStep};
use activetouch_ros::read_recording;
use common::ok;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The taps and poses of a live follow recording agree with its JSON log: one tap, measured
/// pose and belief per step at the step's sensor position, and every step's commanded position
/// among the commanded poses, in order.
fn check_follow_recording(mcap: &Path, log: &Value) {
    let rec = read_recording(mcap).unwrap();
    assert_eq!(rec.command, "follow");
    let steps: Vec<FollowStep> = serde_json::from_value(log["steps"].clone()).unwrap();
    let decisions: Vec<DecisionRecord> = serde_json::from_value(log["decisions"].clone()).unwrap();
    let rec_steps: Vec<FollowStep> = serde_json::from_value(rec.log["steps"].clone()).unwrap();
    let rec_decisions: Vec<DecisionRecord> =
        serde_json::from_value(rec.log["decisions"].clone()).unwrap();
    assert_eq!(rec_steps.len(), steps.len());
    assert_eq!(rec_decisions.len(), decisions.len());
    for (a, b) in rec_steps.iter().zip(&steps) {
        assert_eq!(a.tap, b.tap);
        assert_eq!(a.decided, b.decided);
        for k in 0..2 {
            assert!(
                (a.sensor_mm[k] - b.sensor_mm[k]).abs() < 1e-9,
                "step {}",
                a.tap
            );
            assert!((a.commanded_mm[k] - b.commanded_mm[k]).abs() < 1e-9);
        }
    }
    for (a, b) in rec_decisions.iter().zip(&decisions) {
        assert_eq!(a.tap, b.tap);
        assert!((a.angle_deg - b.angle_deg).abs() < 1e-9);
        assert!((a.probability - b.probability).abs() < 1e-12);
    }
    // Everything else of the log comes back from the metadata.
    for key in [
        "object", "status", "reason", "summary", "seed", "config", "error",
    ] {
        assert_eq!(rec.log[key], log[key], "{key}");
    }
    assert_eq!(rec.taps.len(), steps.len());
    assert_eq!(rec.measured.len(), steps.len());
    assert_eq!(rec.beliefs.len(), steps.len());
    for ((tap, measured), step) in rec.taps.iter().zip(&rec.measured).zip(&steps) {
        let (x, y) = (tap.pose.position.x * 1e3, tap.pose.position.y * 1e3);
        assert!((x - step.sensor_mm[0]).abs() < 1e-6 && (y - step.sensor_mm[1]).abs() < 1e-6);
        assert_eq!(measured.pose.position.x, tap.pose.position.x);
        assert_eq!(tap.values.len(), (tap.n_samples * tap.n_dims) as usize);
        assert!(tap.values.iter().all(|v| v.is_finite()));
    }
    let mut commanded = rec
        .commanded
        .iter()
        .map(|p| (p.pose.position.x * 1e3, p.pose.position.y * 1e3));
    for step in &steps {
        let [x, y] = step.commanded_mm;
        assert!(
            commanded.any(|(cx, cy)| (cx - x).abs() < 1e-6 && (cy - y).abs() < 1e-6),
            "step {}'s commanded position is not among the commanded poses",
            step.tap
        );
    }
    let status = rec.status.unwrap();
    assert_eq!(Value::from(status.status), log["status"]);
    assert_eq!(status.n_taps as usize, steps.len());
}

#[test]
fn follow_records_into_the_run_directory_what_its_log_holds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        d,
        &["--run-dir", "run", "follow", "--object", "disk:radius=20"],
    );
    let plain = json(&d.join("run/run.json"));
    let out = ok(
        d,
        &[
            "--run-dir",
            "recorded",
            "follow",
            "--object",
            "disk:radius=20",
            "--record",
            "run.mcap",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("recorded"), "{stderr}");
    let mcap = d.join("recorded/run.mcap");
    assert!(mcap.exists(), "the recording is in the run directory");
    let log = json(&d.join("recorded/run.json"));
    assert_eq!(log["status"], "closed");
    // Recording does not change the run.
    assert_eq!(log["steps"], plain["steps"]);
    assert_eq!(log["decisions"], plain["decisions"]);
    check_follow_recording(&mcap, &log);
}

#[test]
fn manipulate_and_collect_record_their_logs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        d,
        &[
            "manipulate",
            "--duration-s",
            "5",
            "--out",
            "m.json",
            "--record",
            "m.mcap",
        ],
    );
    let log = json(&d.join("m.json"));
    let rec = read_recording(&d.join("m.mcap")).unwrap();
    assert_eq!(rec.command, "manipulate");
    assert_eq!(
        rec.log["steps"].as_array().unwrap().len(),
        log["steps"].as_array().unwrap().len()
    );
    assert_eq!(rec.log["summary"], log["summary"]);
    assert_eq!(rec.log["alpha"], log["alpha"]);

    let setup = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/setups/tactip-exploration-sim.toml");
    let out = ok(
        d,
        &[
            "collect",
            "--setup",
            setup.to_str().unwrap(),
            "--out",
            "collection",
            "--max-taps",
            "4",
            "--record",
            "c.mcap",
        ],
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rec = read_recording(&d.join("c.mcap")).unwrap();
    assert_eq!(rec.command, "collect");
    assert_eq!(rec.taps.len(), 4, "{:?}", rec.counts);
    assert_eq!(rec.measured.len(), 4);
    assert!(!rec.commanded.is_empty());
    assert_eq!(rec.log["taps"], summary["taps"]);
    assert_eq!(rec.log["status"], "paused");
}

#[test]
fn a_recording_may_not_overwrite_the_run_log() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("run.json"), "{}").unwrap();
    let out = common::fails(
        dir.path(),
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--out",
            "run.json",
            "--record",
            "run.json",
        ],
        "--record run.json is the same file as --out",
    );
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_link_lost_mid_run_keeps_a_readable_recording_of_the_taps_so_far() {
    let port = common::free_udp_port();
    let bin = common::bin();
    let mut command = Command::new(bin);
    command
        .args(["abb", "serve", "--egm-to", &format!("127.0.0.1:{port}")])
        .stderr(Stdio::null());
    let (server, _) = common::spawn_ready(command, "abb serve");
    let dir = tempfile::tempdir().unwrap();
    let (out, mcap) = (dir.path().join("lost.json"), dir.path().join("lost.mcap"));
    let mut command = Command::new(bin);
    command
        .args(["follow", "--object", "disk:radius=20", "--max-taps", "200"])
        .args(["--robot", &format!("egm://127.0.0.1:{port}")])
        .args(["--log", "activetouch_control=info"])
        .arg("--out")
        .arg(&out)
        .arg("--record")
        .arg(&mcap);
    let (mut follow, mut stderr) = common::spawn_until_logged(command, "tap 1 at");
    drop(server);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = follow.wait().unwrap();
    assert_eq!(status.code(), Some(4), "{rest}");
    let log = json(&out);
    assert_eq!(log["status"], "failed");
    assert!(!log["steps"].as_array().unwrap().is_empty());
    check_follow_recording(&mcap, &log);
    let rec = read_recording(&mcap).unwrap();
    assert!(rec.status.unwrap().error.contains("link lost"));
}
