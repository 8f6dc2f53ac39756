//! `activetouch follow | manipulate`: arguments that make no sense (a zero budget, a negative
//! noise, a disturbance beyond the sensor's range) are errors naming them; a disturbance after
//! the run's end is not applied (with a warning, and no recovery reported), and a run cut short
//! before its first decision reports "n/a", not NaN.

mod common;

use common::{activetouch, ok};

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("activetouch-control-cli-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fails_naming(dir: &std::path::Path, args: &[&str], needle: &str) {
    let out = activetouch(dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should have failed");
    assert!(
        err.contains(needle),
        "{args:?}: {err:?} should mention {needle:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn nonsense_budgets_and_noise_are_refused() {
    let dir = scratch("refused");
    let follow = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["follow", "--object", "disk:radius=20", "--out", "f.json"]
            .map(String::from)
            .into();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    for (extra, needle) in [
        (&["--max-taps", "0"][..], "--max-taps must be at least 1"),
        (&["--robot-noise-mm=-1"][..], "--robot-noise-mm"),
        (&["--robot-noise-mm", "inf"][..], "--robot-noise-mm"),
    ] {
        let args = follow(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        fails_naming(&dir, &args, needle);
    }
    fails_naming(
        &dir,
        &["manipulate", "--robot-noise-mm", "NaN", "--out", "m.json"],
        "--robot-noise-mm",
    );
    fails_naming(
        &dir,
        &["manipulate", "--disturbance", "1e6@10", "--out", "m.json"],
        "larger than the sensor's whole location range",
    );
    assert!(!dir.join("f.json").exists() && !dir.join("m.json").exists());
}

#[test]
fn a_run_without_decisions_reports_not_available() {
    let dir = scratch("no-decisions");
    let out = ok(
        &dir,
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
    let dir = scratch("late-disturbance");
    let out = ok(
        &dir,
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
