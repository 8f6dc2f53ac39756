//! Every example setup in `fixtures/setups/` runs in simulation: edge rigs through `collect
//! --robot sim` (a first slice of the grid, then a resume that continues it), the roller rig
//! through `manipulate --setup`.

use std::path::PathBuf;
use std::process::Command;

fn run(args: &[&str]) -> serde_json::Value {
    let output = Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let last = stdout.lines().last().unwrap_or("{}");
    serde_json::from_str(last).unwrap_or(serde_json::Value::Null)
}

#[test]
fn every_example_setup_runs_in_simulation() {
    let fixtures = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/setups");
    let dir = tempfile::tempdir().unwrap();
    let mut ran = 0;
    for entry in std::fs::read_dir(&fixtures).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let setup = path.to_str().unwrap();
        let out = dir.path().join(path.file_stem().unwrap());
        let out = out.to_str().unwrap();
        if text.contains("kind = \"tactip-roller\"") {
            let run_dir = format!("{out}-run");
            run(&[
                "manipulate",
                "--setup",
                setup,
                "--duration-s",
                "10",
                "--run-dir",
                &run_dir,
            ]);
            let log: serde_json::Value =
                serde_json::from_slice(&std::fs::read(format!("{run_dir}/run.json")).unwrap())
                    .unwrap();
            assert!(log.is_object());
        } else {
            let first = run(&[
                "collect",
                "--setup",
                setup,
                "--robot",
                "sim",
                "--out",
                out,
                "--max-taps",
                "6",
            ]);
            assert_eq!(first["paused"], true, "{}", path.display());
            assert_eq!(first["taps_done"], 6);
            let second = run(&[
                "collect",
                "--setup",
                setup,
                "--robot",
                "sim",
                "--out",
                out,
                "--max-taps",
                "4",
            ]);
            assert_eq!(second["taps_done"], 10, "{}", path.display());
        }
        ran += 1;
    }
    assert!(ran >= 4, "expected the example setups, ran {ran}");
}
