//! A rig split across three processes over Zenoh on loopback (feature `zenoh`): a robot node
//! over the simulator, a sensor node (the simulated iCub fingertip), and the loop
//! (`follow --robot zenoh/arm --sensor-device zenoh/probe`). It follows a disk to closure with
//! the decisions of the one-process run for the same seed; killing the sensor node mid-run
//! fails the run (exit 4) with its log and recording kept; a Python `eclipse-zenoh` peer
//! receives the pose topic and decodes it as `geometry_msgs/msg/PoseStamped` with rosbags' CDR
//! decoder (skipped without it unless `ACTIVETOUCH_REQUIRE_ZENOH_PY=1`).
#![cfg(feature = "zenoh")]

mod common;

use common::{bin, free_tcp_port, spawn_ready, KillOnDrop};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

/// Starts `activetouch node …` and returns once it printed its ready line.
fn node(args: &[&str]) -> (KillOnDrop, Value) {
    let mut command = Command::new(bin());
    command.arg("node").args(args).stderr(Stdio::null());
    spawn_ready(command, "node")
}

fn nodes(robot_port: u16, sensor_port: u16) -> (KillOnDrop, KillOnDrop) {
    let robot = node(&[
        "robot",
        "--robot",
        "sim",
        "--name",
        "arm",
        "--zenoh-listen",
        &format!("tcp/127.0.0.1:{robot_port}"),
    ])
    .0;
    let sensor = node(&[
        "sensor",
        "--sensor",
        "icub-edge",
        "--object",
        "disk:radius=20",
        "--seed",
        "1",
        "--name",
        "probe",
        "--zenoh-listen",
        &format!("tcp/127.0.0.1:{sensor_port}"),
    ])
    .0;
    (robot, sensor)
}

/// A model trained on simulated iCub taps (the loop over Zenoh must be given one).
fn model(dir: &Path) {
    common::ok(
        dir,
        &[
            "simulate",
            "dataset",
            "--sensor",
            "icub-edge",
            "--split",
            "train",
            "--seed",
            "1",
            "--out",
            "train.npz",
        ],
    );
    // the iCub's regularising count, as the rig's default iCub model has it (with the CLI's
    // default ε the model cannot follow an edge)
    common::ok(
        dir,
        &[
            "train",
            "--data",
            "train.npz",
            "--epsilon",
            "1e-9",
            "--out",
            "model.bin",
        ],
    );
}

fn split_follow(robot_port: u16, sensor_port: u16, out: &str) -> Command {
    let mut c = Command::new(bin());
    c.args([
        "follow",
        "--object",
        "disk:radius=20",
        "--sensor",
        "icub-edge",
    ])
    .args(["--robot", "zenoh/arm", "--sensor-device", "zenoh/probe"])
    .args(["--model", "model.bin", "--seed", "1", "--out", out])
    .args(["--zenoh-connect", &format!("tcp/127.0.0.1:{robot_port}")])
    .args(["--zenoh-connect", &format!("tcp/127.0.0.1:{sensor_port}")]);
    c
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn three_processes_follow_a_disk_with_the_one_process_decisions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model(d);
    common::ok(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--sensor",
            "icub-edge",
            "--model",
            "model.bin",
            "--seed",
            "1",
            "--robot-noise-mm",
            "0",
            "--out",
            "one.json",
        ],
    );
    let (rp, sp) = (free_tcp_port(), free_tcp_port());
    let _nodes = nodes(rp, sp);
    let out = split_follow(rp, sp, "split.json")
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (one, split) = (json(&d.join("one.json")), json(&d.join("split.json")));
    assert_eq!(split["status"], "closed", "{}", split["reason"]);
    let decisions = |log: &Value| -> Vec<(u64, f64)> {
        log["decisions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| (d["tap"].as_u64().unwrap(), d["angle_deg"].as_f64().unwrap()))
            .collect()
    };
    let (a, b) = (decisions(&one), decisions(&split));
    assert_eq!(a.len(), b.len(), "one process {a:?}\nsplit {b:?}");
    for ((ta, aa), (tb, ab)) in a.iter().zip(&b) {
        assert_eq!(ta, tb);
        assert!((aa - ab).abs() < 1e-6, "decision at tap {ta}: {aa} vs {ab}");
    }
}

#[test]
fn killing_the_sensor_node_mid_run_fails_the_run_and_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model(d);
    let (rp, sp) = (free_tcp_port(), free_tcp_port());
    let (_robot, mut sensor) = nodes(rp, sp);
    let mut command = split_follow(rp, sp, "lost.json");
    command
        .args(["--record", "lost.mcap", "--log", "activetouch_control=info"])
        .current_dir(d);
    let (mut follow, mut stderr) = common::spawn_until_logged(command, "tap 3 at");
    let _ = sensor.0.kill();
    let _ = sensor.0.wait();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = follow.wait().unwrap();
    assert_eq!(status.code(), Some(4), "{rest}");
    let log = json(&d.join("lost.json"));
    assert_eq!(log["status"], "failed");
    let taps = log["steps"].as_array().unwrap().len();
    assert!(taps >= 3, "{taps} taps kept");
    assert!(
        log["error"].as_str().unwrap().contains("zenoh/probe"),
        "{}",
        log["error"]
    );
    let rec = activetouch_ros::read_recording(&d.join("lost.mcap")).unwrap();
    assert_eq!(rec.taps.len(), taps);
    assert_eq!(rec.status.unwrap().status, "failed");
}

fn zenoh_python() -> Option<String> {
    let python = std::env::var("ACTIVETOUCH_ZENOH_PYTHON").unwrap_or_else(|_| "python3".into());
    let required = std::env::var("ACTIVETOUCH_REQUIRE_ZENOH_PY").is_ok_and(|v| v == "1");
    let probe = Command::new(&python)
        .args(["-c", "import zenoh, rosbags"])
        .output();
    let why = match probe {
        Ok(out) if out.status.success() => return Some(python),
        Ok(out) => String::from_utf8_lossy(&out.stderr).trim().to_string(),
        Err(e) => e.to_string(),
    };
    assert!(
        !required,
        "ACTIVETOUCH_REQUIRE_ZENOH_PY=1 but {python}: {why}"
    );
    eprintln!("skipped: {python} has no eclipse-zenoh / rosbags ({why})");
    None
}

#[test]
fn a_python_zenoh_peer_decodes_the_pose_topic_as_pose_stamped() {
    let Some(python) = zenoh_python() else { return };
    let port = free_tcp_port();
    let (_robot, ready) = node(&[
        "robot",
        "--robot",
        "sim",
        "--name",
        "arm",
        "--zenoh-listen",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    assert!(ready["keys"][1].as_str().unwrap().contains("PoseStamped_"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/zenoh_pose_subscriber.py");
    let mut sub = Command::new(&python)
        .arg(script)
        .arg(format!("tcp/127.0.0.1:{port}"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // kept open: the subscriber prints its pose line here later
    let mut reader = BufReader::new(sub.stdout.take().unwrap());
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "subscribed");
    // The loop's side: connect as a robot client and move; the node publishes each pose.
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin())
        .args(["follow", "--object", "disk:radius=20", "--max-taps", "2"])
        .args(["--robot", "zenoh/arm"])
        .args(["--zenoh-connect", &format!("tcp/127.0.0.1:{port}")])
        .args(["--out", "run.json"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut stdout = String::new();
    reader.read_line(&mut stdout).unwrap();
    let done = sub.wait_with_output().unwrap();
    assert!(
        done.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let pose: Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(pose["frame_id"], "work_object");
    // rmw_zenoh's attachment: a sequence number from 1, a source time in ns, a 16-byte GID.
    assert!(pose["sequence_number"].as_i64().unwrap() >= 1, "{pose}");
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64;
    let age_s = (now_ns - pose["source_timestamp"].as_i64().unwrap()) as f64 * 1e-9;
    assert!((0.0..600.0).contains(&age_s), "{pose}");
    assert_eq!(pose["gid_len"], 16, "{pose}");
    // rmw_zenoh's graph sees the node and its publisher of the pose topic, with its type hash.
    let tokens: Vec<&str> = pose["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    let split = |t: &&str| t.split('/').map(str::to_string).collect::<Vec<_>>();
    assert!(
        tokens
            .iter()
            .map(split)
            .any(|p| p.len() == 9 && p[5] == "NN" && p[8] == "activetouch_arm"),
        "{tokens:?}"
    );
    assert!(
        tokens.iter().map(split).any(|p| p.len() == 13
            && p[5] == "MP"
            && p[9] == "%activetouch%arm%pose"
            && p[10] == "geometry_msgs::msg::dds_::PoseStamped_"
            && p[11] == "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"),
        "{tokens:?}"
    );
    let norm: f64 = ["qx", "qy", "qz", "qw"]
        .iter()
        .map(|k| pose[k].as_f64().unwrap().powi(2))
        .sum();
    assert!((norm - 1.0).abs() < 1e-9, "{pose}");
    // Positions are metres (REP-103): the disk's rim is 0.02 m from its centre.
    let r = pose["x"]
        .as_f64()
        .unwrap()
        .hypot(pose["y"].as_f64().unwrap());
    assert!(r < 0.2, "{pose}");
}
