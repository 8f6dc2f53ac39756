//! `--setup FILE` supplies a command's flags from the setup's `[<command>]` table (the command
//! line wins), and `--run-dir DIR` writes a self-describing run directory.

mod common;

use common::{activetouch, ok, simulate_icub_datasets};

const SETUP: &str = r#"
seed = 5
[robot]
kind = "sim"
[sensor]
kind = "icub-edge"
[grid]
locations = { start_mm = 0, step_mm = 1, count = 18 }
identities = { start_deg = 0, step_deg = 30, count = 12 }
[train]
bins = 40
[validate]
mode = "active"
thresholds = [0.5, 0.9]
iterations = 50
"#;

#[test]
fn setup_tables_supply_flags_and_run_dirs_describe_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SETUP).unwrap();
    simulate_icub_datasets(d);
    ok(
        d,
        &[
            "train",
            "--setup",
            "rig.toml",
            "--data",
            "train.npz",
            "--run-dir",
            "runs/train",
        ],
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/train/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["command"], "train");
    assert_eq!(manifest["config"]["status"], "ok");
    let args: Vec<String> =
        serde_json::from_value(manifest["config"]["arguments"].clone()).unwrap();
    assert!(args.windows(2).any(|w| w == ["--bins", "40"]), "{args:?}");
    assert!(d.join("runs/train/model.bin").is_file());
    assert!(d.join("runs/train/setup.toml").is_file());

    // The setup says active; the command line's passive wins. The setup's seed fills --seed.
    ok(
        d,
        &[
            "validate",
            "--setup",
            "rig.toml",
            "--model",
            "runs/train/model.bin",
            "--data",
            "test.npz",
            "--mode",
            "passive",
            "--run-dir",
            "runs/val",
        ],
    );
    let result: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/val/validation.json")).unwrap())
            .unwrap();
    assert_eq!(result["mode"], "passive");
    assert_eq!(result["seed"], 5);
    assert_eq!(result["iterations"], 50);
    assert_eq!(result["results"].as_array().unwrap().len(), 2);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/val/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["seed"], 5);
}

#[test]
fn a_bad_setup_table_is_an_error_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SETUP.replace("bins = 40", "binz = 40")).unwrap();
    let out = activetouch(
        d,
        &[
            "train", "--setup", "rig.toml", "--data", "x.npz", "--out", "m.bin",
        ],
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--binz"), "{stderr}");
    let out = activetouch(
        d,
        &[
            "train",
            "--setup",
            "missing.toml",
            "--data",
            "x.npz",
            "--out",
            "m.bin",
        ],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

/// `--run-dir` and `--setup` are global options: given before the subcommand they act as after
/// it (they were silently ignored there), and `--setup` on a command that reads no setup is
/// an error rather than ignored.
#[test]
fn global_options_before_the_subcommand_are_honoured() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SETUP).unwrap();
    simulate_icub_datasets(d);
    ok(
        d,
        &[
            "--run-dir",
            "runs/before",
            "--setup",
            "rig.toml",
            "train",
            "--data",
            "train.npz",
        ],
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/before/manifest.json")).unwrap())
            .unwrap();
    let args: Vec<String> =
        serde_json::from_value(manifest["config"]["arguments"].clone()).unwrap();
    assert!(args.windows(2).any(|w| w == ["--bins", "40"]), "{args:?}");
    assert!(d.join("runs/before/model.bin").is_file());

    let rig = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/setups/icub-angle-position-sim.toml");
    let rig = rig.to_str().unwrap();
    let collect = ok(
        d,
        &["--setup", rig, "collect", "--out", "col", "--max-taps", "2"],
    );
    assert!(String::from_utf8_lossy(&collect.stdout).contains("\"taps_done\":2"));

    let out = activetouch(
        d,
        &[
            "--setup",
            "rig.toml",
            "simulate",
            "dataset",
            "--sensor",
            "icub-edge",
            "--split",
            "train",
            "--out",
            "x.npz",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("not to `simulate`"),
        "{err}"
    );
    assert!(!d.join("x.npz").exists());
}

/// A run directory holds one run: a second run into it is refused and the first run's manifest
/// and output stay as they were.
#[test]
fn a_second_run_into_a_run_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate_icub_datasets(d);
    let train = |bins: &str| {
        activetouch(
            d,
            &[
                "train",
                "--data",
                "train.npz",
                "--bins",
                bins,
                "--run-dir",
                "runs/one",
            ],
        )
    };
    assert!(train("40").status.success());
    let (manifest, model) = (
        std::fs::read(d.join("runs/one/manifest.json")).unwrap(),
        std::fs::read(d.join("runs/one/model.bin")).unwrap(),
    );
    let again = train("20");
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success(), "the second run was accepted");
    assert!(err.contains("already holds a run (`train`"), "{err}");
    assert_eq!(
        std::fs::read(d.join("runs/one/manifest.json")).unwrap(),
        manifest
    );
    assert_eq!(std::fs::read(d.join("runs/one/model.bin")).unwrap(), model);
}

#[test]
fn follow_takes_its_sensor_from_the_setup() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SETUP).unwrap();
    let follow = |setup: &str, extra: &[&str]| {
        let mut args = vec![
            "follow",
            "--setup",
            setup,
            "--object",
            "disk:radius=20",
            "--max-taps",
            "2",
            "--out",
            "f.json",
        ];
        args.extend(extra);
        activetouch(d, &args)
    };
    let sensor_of_run = || {
        let run: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("f.json")).unwrap()).unwrap();
        run["sensor"].as_str().unwrap().to_string()
    };
    // the setup's icub-edge, not follow's tactip-edge default; the command line still wins
    // (two taps spend the budget: exit 3, the run log written)
    assert_eq!(follow("rig.toml", &[]).status.code(), Some(3));
    assert_eq!(sensor_of_run(), "icub-edge");
    assert_eq!(
        follow("rig.toml", &["--sensor", "tactip-edge"])
            .status
            .code(),
        Some(3)
    );
    assert_eq!(sensor_of_run(), "tactip-edge");

    // a hardware sensor in the setup becomes --sensor-device, which needs a model of its own
    let hardware = SETUP.replace(
        "kind = \"icub-edge\"",
        "kind = \"icub-can\"\ndevice = \"can7\"",
    );
    std::fs::write(d.join("hw.toml"), hardware).unwrap();
    let out = follow("hw.toml", &["--robot", "egm://127.0.0.1:9"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--sensor-device can7"), "{err}");

    let roller = SETUP.replace("kind = \"icub-edge\"", "kind = \"tactip-roller\"");
    std::fs::write(d.join("roller.toml"), roller).unwrap();
    let out = follow("roller.toml", &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("`follow` needs an edge sensor"));
}
