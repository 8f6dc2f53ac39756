//! The closed loop through the real protocols: `activetouch follow --robot rapid://…` against
//! the virtual ABB controller (`activetouch abb serve`), with the simulated TacTip tapping at the
//! pose the controller reports. The traced contour must match the pure simulation's quality.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_activetouch")
}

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
    let mut server = Command::new(bin())
        .args([
            "abb",
            "serve",
            "--rapid",
            "127.0.0.1:0",
            "--time-scale",
            "100",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(server.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).unwrap();
    let addr = ready["rapid"].as_str().unwrap().to_string();

    let dir = tempfile::tempdir().unwrap();
    let wire = follow(&format!("rapid://{addr}"), &dir.path().join("wire.json"));
    let _ = server.kill();
    let _ = server.wait();
    let sim = follow("sim", &dir.path().join("sim.json"));

    assert_eq!(wire["status"], "closed", "{}", wire["reason"]);
    assert_eq!(sim["status"], "closed", "{}", sim["reason"]);
    let error =
        |run: &serde_json::Value| run["summary"]["mean_position_error_mm"].as_f64().unwrap();
    assert!(
        error(&wire) < 1.5,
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
