//! `--run-dir` run directories carry figures drawn from the run's own output, listed in the
//! manifest: follow and manipulate in simulation, train and validate on simulated datasets; a
//! failed run still leaves a manifest that says it failed and why.

use activetouch_experiments::run_figures::decoded_png_size;
use std::path::Path;

mod common;

use common::{activetouch, ok, simulate_icub_datasets};

fn manifest(run: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(run.join("manifest.json")).unwrap()).unwrap()
}

/// Checks that the manifest lists exactly `names`, that every listed file exists inside the run
/// directory, and that every PNG decodes to the size the manifest gives.
fn assert_figures(run: &Path, names: &[&str]) {
    let m = manifest(run);
    let status = m["config"]["status"].as_str().unwrap();
    // A follow cut short by its budget is `lost` (exit 3); its figures are drawn all the same.
    assert!(["ok", "lost"].contains(&status), "{m:#}");
    let figures = m["figures"].as_array().expect("a figures list");
    let listed: Vec<&str> = figures
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(listed, names, "{}", run.display());
    for f in figures {
        let files: Vec<&str> = f["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_str().unwrap())
            .collect();
        assert_eq!(files.len(), 2);
        let svg = std::fs::read_to_string(run.join(files[0])).unwrap();
        assert!(svg.starts_with("<svg"), "{}", files[0]);
        let size = decoded_png_size(&run.join(files[1])).unwrap();
        assert_eq!(serde_json::json!(size), f["size_px"]);
    }
    assert!(m.get("figures_error").is_none(), "{m:#}");
}

#[test]
fn follow_and_manipulate_run_directories_hold_their_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 40 taps do not close the contour: exit 3 and status `lost`, figures drawn all the same.
    let out = activetouch(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--max-taps",
            "40",
            "--run-dir",
            "runs/follow",
        ],
    );
    assert_eq!(out.status.code(), Some(3));
    let run = d.join("runs/follow");
    assert_eq!(manifest(&run)["config"]["status"], "lost");
    assert_figures(&run, &["trajectory", "belief", "errors"]);
    // The seed left at its default is recovered from the run log.
    assert_eq!(manifest(&run)["seed"], 1);
    let log: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(log["steps"].as_array().unwrap().len(), 40);

    // 10 s after the disturbance is too short to recover: exit 3, status `lost`, figures drawn.
    let out = activetouch(
        d,
        &[
            "manipulate",
            "--duration-s",
            "20",
            "--disturbance",
            "10@10",
            "--seed",
            "4",
            "--run-dir",
            "runs/manipulate",
        ],
    );
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = d.join("runs/manipulate");
    assert_figures(&run, &["trajectory", "belief", "errors"]);
    let log: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    let step = &log["steps"][3];
    let p = step["map_probability"].as_f64().unwrap();
    assert!(p > 0.0 && p <= 1.0, "{step}");
    let band = step["credible_90_mm"].as_array().unwrap();
    assert!(
        band[0].as_f64().unwrap() <= band[1].as_f64().unwrap(),
        "{step}"
    );
    let trajectory = std::fs::read_to_string(run.join("figures/trajectory.svg")).unwrap();
    assert!(trajectory.contains("disturbance"));
}

#[test]
fn train_and_validate_run_directories_hold_their_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate_icub_datasets(d);
    ok(
        d,
        &[
            "train",
            "--data",
            "train.npz",
            "--bins",
            "40",
            "--run-dir",
            "runs/train",
        ],
    );
    assert_figures(&d.join("runs/train"), &["classes"]);
    let svg = std::fs::read_to_string(d.join("runs/train/figures/classes.svg")).unwrap();
    assert!(svg.contains("own-class log-likelihood"));
    ok(
        d,
        &[
            "validate",
            "--model",
            "runs/train/model.bin",
            "--data",
            "test.npz",
            "--mode",
            "active",
            "--thresholds",
            "0.3,0.6,0.9",
            "--iterations",
            "30",
            "--seed",
            "3",
            "--run-dir",
            "runs/validate",
        ],
    );
    assert_figures(&d.join("runs/validate"), &["errors"]);
}

#[test]
fn a_failed_run_leaves_a_manifest_saying_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = activetouch(
        d,
        &[
            "follow",
            "--object",
            "no-such-shape.json",
            "--run-dir",
            "runs/bad",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let m = manifest(&d.join("runs/bad"));
    assert_eq!(m["config"]["status"], "bad-input");
    assert!(
        m["config"]["error"]
            .as_str()
            .unwrap()
            .contains("no-such-shape.json"),
        "{m:#}"
    );
    assert_eq!(m["figures"], serde_json::json!([]));
    assert!(m["finished_unix_s"].as_u64().is_some());
}
