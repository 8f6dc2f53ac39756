//! `--setup FILE` supplies a command's options from the setup's `[<command>]` table as typed
//! values (the command line wins), and `--run-dir DIR` writes a self-describing run directory.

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
    let train = ok(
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
    assert!(
        String::from_utf8_lossy(&train.stdout).contains(" 40 bins,"),
        "the setup's bins = 40: {}",
        String::from_utf8_lossy(&train.stdout)
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/train/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["command"], "train");
    assert_eq!(manifest["config"]["status"], "ok");
    assert_eq!(manifest["config"]["setup"]["path"], "rig.toml");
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

/// Flags win over the setup's table for `train`, `likelihood` and `validate`, and the table
/// may hold any of their flags, `seed` included (it was refused as a repeated `--seed`).
#[test]
fn flags_override_the_setup_and_seed_may_be_a_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let setup = SETUP.replace(
        "iterations = 50",
        "iterations = 50\nseed = 9\nout = \"v.json\"",
    ) + "[likelihood]\nmodel = \"m.bin\"\ndata = \"test.npz\"\nout = \"ll.npz\"\n";
    std::fs::write(d.join("rig.toml"), setup).unwrap();
    simulate_icub_datasets(d);
    let train = ok(
        d,
        &[
            "train",
            "--setup",
            "rig.toml",
            "--data",
            "train.npz",
            "--bins",
            "20",
            "--out",
            "m.bin",
        ],
    );
    assert!(
        String::from_utf8_lossy(&train.stdout).contains(" 20 bins,"),
        "--bins 20 over the setup's 40: {}",
        String::from_utf8_lossy(&train.stdout)
    );
    // every key of [likelihood] from the setup, none on the command line
    ok(d, &["likelihood", "--setup", "rig.toml"]);
    assert!(d.join("ll.npz").is_file());
    let validate = |extra: &[&str]| {
        let mut args = vec![
            "validate", "--setup", "rig.toml", "--model", "m.bin", "--data", "test.npz",
        ];
        args.extend(extra);
        ok(d, &args);
        serde_json::from_slice::<serde_json::Value>(&std::fs::read(d.join("v.json")).unwrap())
            .unwrap()
    };
    let from_table = validate(&[]);
    assert_eq!(
        (
            &from_table["seed"],
            &from_table["mode"],
            &from_table["iterations"]
        ),
        (&9.into(), &"active".into(), &50.into())
    );
    let flagged = validate(&["--seed", "4", "--iterations", "30", "--thresholds", "0.7"]);
    assert_eq!(flagged["seed"], 4);
    assert_eq!(flagged["iterations"], 30);
    assert_eq!(flagged["results"].as_array().unwrap().len(), 1);
}

#[test]
fn a_bad_setup_table_is_an_error_naming_file_table_key_and_the_accepted_keys() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SETUP.replace("bins = 40", "binz = 40")).unwrap();
    let out = activetouch(
        d,
        &[
            "train", "--setup", "rig.toml", "--data", "x.npz", "--out", "m.bin",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("rig.toml: [train] `binz`: unknown key")
            && stderr.contains("data, bins, epsilon, out"),
        "{stderr}"
    );
    // a wrong type names the key and the value it got
    for (table, from, to, command) in [
        ("train", "bins = 40", "bins = \"many\"", "train"),
        (
            "validate",
            "iterations = 50",
            "iterations = 2.5",
            "validate",
        ),
        (
            "validate",
            "mode = \"active\"",
            "mode = \"sideways\"",
            "validate",
        ),
    ] {
        std::fs::write(d.join("typed.toml"), SETUP.replace(from, to)).unwrap();
        let mut args = vec![
            command,
            "--setup",
            "typed.toml",
            "--data",
            "x.npz",
            "--out",
            "o",
        ];
        if command == "validate" {
            args.extend(["--model", "m.bin"]);
        }
        let out = activetouch(d, &args);
        let key = from.split(' ').next().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(&format!("typed.toml: [{table}] `{key}`"))
                && stderr.contains(to.split(" = ").nth(1).unwrap()),
            "{stderr}"
        );
    }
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
    let train = ok(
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
    assert!(String::from_utf8_lossy(&train.stdout).contains(" 40 bins,"));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("runs/before/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["config"]["setup"]["path"], "rig.toml");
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
