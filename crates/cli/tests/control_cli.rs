//! `activetouch follow | manipulate`: arguments that make no sense (a zero budget, a negative
//! noise, a disturbance beyond the sensor's range) are errors naming them; a disturbance after
//! the run's end is not applied (with a warning, and no recovery reported), and a run cut short
//! before its first decision reports "n/a", not NaN (and exits 3: the budget ran out).

mod common;

use common::{activetouch, fails, ok};

#[test]
fn nonsense_budgets_and_noise_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let follow = ["follow", "--object", "disk:radius=20", "--out", "f.json"];
    for (extra, needle) in [
        (&["--max-taps", "0"][..], "--max-taps must be at least 1"),
        (&["--robot-noise-mm=-1"][..], "--robot-noise-mm"),
        (&["--robot-noise-mm", "inf"][..], "--robot-noise-mm"),
    ] {
        let args: Vec<&str> = follow.iter().chain(extra).copied().collect();
        fails(dir, &args, needle);
    }
    fails(
        dir,
        &["manipulate", "--robot-noise-mm", "NaN", "--out", "m.json"],
        "--robot-noise-mm",
    );
    fails(
        dir,
        &["manipulate", "--disturbance", "1e6@10", "--out", "m.json"],
        "larger than the sensor's whole location range",
    );
    assert!(!dir.join("f.json").exists() && !dir.join("m.json").exists());
}

#[test]
fn a_run_without_decisions_reports_not_available() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = activetouch(
        dir,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--max-taps",
            "2",
            "--out",
            "f.json",
        ],
    );
    // The budget is spent before the contour closes: exit status 3 (run lost), log written.
    assert_eq!(out.status.code(), Some(3));
    let line = String::from_utf8_lossy(&out.stdout);
    assert!(line.contains("0 decisions"), "{line}");
    assert!(line.contains("n/a taps/decision"), "{line}");
    assert!(!line.contains("NaN"), "{line}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("f.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "budget");
    assert!(run["summary"]["mean_angle_error_deg"].is_null());
}

#[test]
fn a_disturbance_after_the_end_of_a_shortened_run_is_not_applied() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = ok(
        dir,
        &[
            "manipulate",
            "--disturbance",
            "20@50",
            "--duration-s",
            "3",
            "--out",
            "m.json",
        ],
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(stderr.contains("it is not applied"), "{stderr}");
    assert!(!stdout.contains("recover"), "{stdout}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).unwrap()).unwrap();
    assert_eq!(run["disturbance"]["applied"], false);
    assert!(run["recovery_time_s"].is_null());
}

#[test]
fn a_log_filter_that_does_not_parse_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let follow = ["follow", "--object", "disk:radius=20", "--out", "f.json"];
    for bad in ["activetouch_control=infoo", "[[["] {
        let args: Vec<&str> = ["--log", bad].iter().chain(&follow).copied().collect();
        fails(dir, &args, "--log (or ACTIVETOUCH_LOG)");
    }
    assert!(!dir.join("f.json").exists(), "nothing ran");
}
