//! The closed loop through the real protocols: `activetouch follow --robot rapid://…` against
//! the virtual ABB controller (`activetouch abb serve`), with the simulated TacTip tapping at the
//! pose the controller reports. The traced contour must match the pure simulation's quality.
//! Over EGM: the run log's link report, a link lost mid-run, Ctrl-C, and `collect` from a
//! setup whose robot is `egm` (with a candump replay as the iCub sensor).

mod common;

use common::{bin, free_udp_port, ok, spawn_ready, spawn_until_logged, KillOnDrop};
use std::io::BufReader;
use std::process::{Command, Stdio};

fn follow(robot: &str, out: &std::path::Path) -> serde_json::Value {
    let output = Command::new(bin())
        .args([
            "follow",
            "--object",
            "disk:radius=20",
            "--robot",
            robot,
            "--seed",
            "1",
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "follow --robot {robot} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&std::fs::read(out).unwrap()).unwrap()
}

#[test]
fn following_over_rapid_matches_the_pure_simulation() {
    let (server, addr) = rapid_controller();

    let dir = tempfile::tempdir().unwrap();
    let wire = follow(&format!("rapid://{addr}"), &dir.path().join("wire.json"));
    drop(server);
    let sim = follow("sim", &dir.path().join("sim.json"));

    assert_eq!(wire["status"], "closed", "{}", wire["reason"]);
    assert_eq!(sim["status"], "closed", "{}", sim["reason"]);
    let error =
        |run: &serde_json::Value| run["summary"]["mean_position_error_mm"].as_f64().unwrap();
    // The simulated TacTip presses deeper on the disk than on its training edge and settles
    // ≈ 2.5 mm outside it (docs/simulation.md); the bound is the hidden outlines' one.
    assert!(
        error(&wire) < 3.0,
        "position error over the wire {}",
        error(&wire)
    );
    assert!(
        (error(&wire) - error(&sim)).abs() < 0.5,
        "wire {} vs sim {}",
        error(&wire),
        error(&sim)
    );
}

/// `abb serve` with `args`; returns once it has printed its ready line (JSON, the bound
/// addresses).
fn controller(args: &[&str]) -> (KillOnDrop, serde_json::Value) {
    let mut command = Command::new(bin());
    command
        .args(["abb", "serve"])
        .args(args)
        .stderr(Stdio::null());
    spawn_ready(command, "abb serve")
}

/// The RAPID server on a free port, 100× faster than real time, and its address.
fn rapid_controller() -> (KillOnDrop, String) {
    let (server, ready) = controller(&["--rapid", "127.0.0.1:0", "--time-scale", "100"]);
    (server, ready["rapid"].as_str().unwrap().to_string())
}

/// `abb serve` sending EGM to `port`.
fn egm_controller(port: u16) -> KillOnDrop {
    let (server, ready) = controller(&["--egm-to", &format!("127.0.0.1:{port}")]);
    assert!(ready["egm_to"].is_string(), "ready line: {ready}");
    server
}

/// Starts `follow` over EGM to `port` with per-tap logs on stderr and returns it once it has
/// logged its first tap (with the rest of its stderr).
fn follow_until_first_tap(
    port: u16,
    out: &std::path::Path,
    run_dir: Option<&std::path::Path>,
) -> (std::process::Child, BufReader<std::process::ChildStderr>) {
    let mut command = Command::new(bin());
    if let Some(dir) = run_dir {
        command.arg("--run-dir").arg(dir);
    }
    command
        .args(["follow", "--object", "disk:radius=20", "--max-taps", "200"])
        .args(["--robot", &format!("egm://127.0.0.1:{port}")])
        .args(["--log", "activetouch_control=info"])
        .arg("--out")
        .arg(out);
    spawn_until_logged(command, "tap 1 at")
}

#[test]
fn ctrl_c_stops_an_egm_run_between_taps_and_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_udp_port();
    let server = egm_controller(port);
    let out = dir.path().join("stopped.json");
    let (mut follow, mut stderr) = follow_until_first_tap(port, &out, None);
    let interrupt = Command::new("kill")
        .args(["-INT", &follow.id().to_string()])
        .status()
        .unwrap();
    assert!(interrupt.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = follow.wait().unwrap();
    drop(server);
    assert_eq!(status.code(), Some(5), "a stopped run exits 5");
    assert!(rest.contains("stop requested after"), "{rest}");
    let run: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(run["status"], "stopped", "{}", run["reason"]);
    assert!(!run["steps"].as_array().unwrap().is_empty());
    assert!(run["error"].is_null());
    assert_eq!(run["egm"]["counters"]["link_losses"], 0);
}

#[test]
fn egm_run_logs_report_the_link_and_a_lost_link_keeps_the_taps_so_far() {
    let dir = tempfile::tempdir().unwrap();

    // A short run: the log carries the link's counters and the answering thread's scheduling.
    let port = free_udp_port();
    let server = egm_controller(port);
    let out = dir.path().join("short.json");
    let output = Command::new(bin())
        .args(["follow", "--object", "disk:radius=20", "--max-taps", "2"])
        .args(["--robot", &format!("egm://127.0.0.1:{port}?realtime=10")])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    drop(server);
    // Two taps spend the budget: exit 3 (run lost), the log and link report written.
    assert_eq!(
        output.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("egm: "));
    let run: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(run["status"], "budget");
    assert!(run["error"].is_null());
    let egm = &run["egm"];
    assert!(egm["counters"]["answered"].as_u64().unwrap() > 0, "{egm}");
    assert_eq!(egm["counters"]["link_losses"], 0, "{egm}");
    assert_eq!(egm["link"], "Alive", "{egm}");
    let scheduling = egm["scheduling"]["status"].as_str().unwrap();
    assert!(["granted", "refused"].contains(&scheduling), "{egm}");

    // The controller goes away after the first tap: the run fails, and its log still holds
    // that tap, the error and the lost link.
    let port = free_udp_port();
    let server = egm_controller(port);
    let out = dir.path().join("lost.json");
    let run_dir = dir.path().join("lost-run");
    let (mut follow, mut stderr) = follow_until_first_tap(port, &out, Some(&run_dir));
    drop(server);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = follow.wait().unwrap();
    assert!(!status.success(), "a lost link must fail the command");
    assert!(
        rest.contains("what it recorded is in"),
        "the error names the log: {rest}"
    );
    let run: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(run["status"], "failed", "{}", run["reason"]);
    assert!(!run["steps"].as_array().unwrap().is_empty());
    assert!(
        run["error"].as_str().unwrap().contains("link lost"),
        "{}",
        run["error"]
    );
    assert_eq!(run["egm"]["counters"]["link_losses"], 1);
    assert!(run["egm"]["link"]["Lost"].is_object(), "{}", run["egm"]);

    // The run directory says the run failed, and still holds its log and figures.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run_dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["config"]["status"], "device-failure", "{manifest}");
    assert_eq!(status.code(), Some(4), "a device failure exits 4");
    assert!(
        manifest["config"]["error"]
            .as_str()
            .unwrap()
            .contains("link lost"),
        "{manifest}"
    );
    assert!(run_dir.join("lost.json").exists(), "the log is copied in");
    let figures = manifest["figures"].as_array().unwrap();
    assert!(!figures.is_empty(), "{manifest}");
    for file in figures.iter().flat_map(|f| f["files"].as_array().unwrap()) {
        assert!(run_dir.join(file.as_str().unwrap()).exists(), "{file}");
    }
}

/// Writes `dir/tip.log`: a candump log of `n` readings of the iCub fingertip (board 14,
/// triangle 0), with one taxel varying, for a replayed iCub sensor.
fn icub_candump(dir: &std::path::Path, n: u32) -> std::path::PathBuf {
    let mut log = String::new();
    for i in 0..n {
        let t = 100.0 + 0.02 * f64::from(i);
        let v = 0xF5 - (i % 7) * 3;
        log.push_str(&format!("({t:.6}) can0 4E0#40F0F5F5{v:02X}F5F5F5\n"));
        log.push_str(&format!(
            "({:.6}) can0 4E0#C0F5F5{v:02X}F5F50000\n",
            t + 0.0004
        ));
    }
    let path = dir.join("tip.log");
    std::fs::write(&path, log).unwrap();
    path
}

/// A two-tap setup for `collect` over a wire robot (`kind` at `address`), with an iCub
/// candump replay (80 readings) written into `dir` as the sensor. The work object is turned
/// 180° about y.
fn wire_collect_setup(dir: &std::path::Path, kind: &str, address: &str) -> std::path::PathBuf {
    icub_candump(dir, 80);
    let setup = format!(
        r#"name = "iCub over the wire"
seed = 1

[robot]
kind = "{kind}"
address = "{address}"
work_object = [400, 0, 100, 0, 0, 1, 0]
speed = {{ linear_mm_s = 50, angular_deg_s = 30 }}

[robot.safety]
min_mm = [-100, -100, -20]
max_mm = [100, 100, 50]
z_floor_mm = -20
max_step_mm = 1000
max_rotation_deg = 360
max_linear_speed_mm_s = 50
max_angular_speed_deg_s = 360
allow_frame_changes = true
policy = "refuse"

[sensor]
kind = "icub-can"
device = "{}"

[grid]
locations = {{ start_mm = 0, step_mm = 1, count = 2 }}
identities = {{ start_deg = 0, step_deg = 5, count = 1 }}
repeats = 1

[tap]
approach_height_mm = 3
press_depth_mm = 1
n_samples = 2
"#,
        dir.join("tip.log").display()
    );
    let path = dir.join(format!("{kind}.toml"));
    std::fs::write(&path, setup).unwrap();
    path
}

/// Runs `collect --setup setup --out out`, checks that it recorded both taps and returns its
/// summary.
fn collect_two_taps(setup: &std::path::Path, out: &std::path::Path) -> serde_json::Value {
    let output = Command::new(bin())
        .arg("collect")
        .arg("--setup")
        .arg(setup)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(summary["recorded"], 2, "{summary}");
    assert!(out.join("dataset.npz").exists());
    summary
}

/// The setup names the robot as `egm` at host:port, as the setup format documents; the work
/// object is applied on this side.
#[test]
fn collect_over_egm_from_a_setup_records_its_taps() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_udp_port();
    let setup = wire_collect_setup(dir.path(), "egm", &format!("127.0.0.1:{port}"));
    let server = egm_controller(port);
    let summary = collect_two_taps(&setup, &dir.path().join("taps.npz"));
    drop(server);
    let egm = &summary["egm"];
    assert!(
        egm["counters"]["answered"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert_eq!(egm["link"], "Alive", "{summary}");
}

#[test]
fn collect_over_rapid_from_a_setup_records_its_taps() {
    let dir = tempfile::tempdir().unwrap();
    let (server, addr) = rapid_controller();
    let setup = wire_collect_setup(dir.path(), "rapid", &addr);
    let summary = collect_two_taps(&setup, &dir.path().join("taps.npz"));
    drop(server);
    assert!(
        summary["egm"].is_null(),
        "no EGM link over RAPID: {summary}"
    );
}

#[test]
fn follow_over_egm_with_a_replayed_icub_as_the_real_sensor() {
    let dir = tempfile::tempdir().unwrap();
    // 10 baseline readings and 100 samples per tap: three taps need 310
    let log = icub_candump(dir.path(), 400);
    let simulate = [
        "simulate",
        "dataset",
        "--sensor",
        "icub-edge",
        "--split",
        "train",
        "--out",
        "train.npz",
    ];
    ok(dir.path(), &simulate);
    ok(
        dir.path(),
        &["train", "--data", "train.npz", "--out", "m.bin"],
    );
    let model = dir.path().join("m.bin");
    let follow = |robot: &str, extra: &[&str], out: &std::path::Path| {
        Command::new(bin())
            .args([
                "follow",
                "--object",
                "disk:radius=20",
                "--sensor",
                "icub-edge",
            ])
            .args(["--robot", robot, "--max-taps", "3"])
            .arg("--sensor-device")
            .arg(&log)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let refused = |output: std::process::Output, says: &str| {
        let err = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && err.contains(says), "{err}");
    };
    let out = dir.path().join("run.json");
    refused(follow("sim", &[], &out), "a real sensor needs a real robot");
    refused(
        follow("egm://127.0.0.1:9", &[], &out),
        "give the --model trained on this sensor's taps",
    );

    let port = free_udp_port();
    let server = egm_controller(port);
    let model_arg = model.to_str().unwrap();
    let output = follow(
        &format!("egm://127.0.0.1:{port}"),
        &["--model", model_arg],
        &out,
    );
    drop(server);
    assert_eq!(
        output.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let run: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(run["status"], "budget", "{}", run["reason"]);
    assert_eq!(run["steps"].as_array().unwrap().len(), 3);
    assert_eq!(run["sensor_device"], log.to_str().unwrap());
    assert!(run["egm"]["counters"]["answered"].as_u64().unwrap() > 0);
}
