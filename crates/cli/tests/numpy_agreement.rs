//! `activetouch likelihood` against the independent numpy likelihood `scripts/numpy_likelihood.py`
//! (`numpy.allclose` on the written `loglik`), and `activetouch validate` against the independent
//! numpy Monte Carlo validation
//! `scripts/numpy_validate.py` (its own training, likelihoods, trials and random numbers, written
//! from the papers): on the same `.npz` files, with the same model settings, every
//! mean (angle error, position error, reaction time per threshold, passive and active) must lie
//! within four standard errors. A deliberately shifted result must be refused, so the comparison
//! can fail. Skipped, with a printed reason, without python3 + numpy — unless
//! `ACTIVETOUCH_REQUIRE_NUMPY=1` (as `.ci/run` sets), which makes a missing numpy a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use activetouch_perception::npy::{read_npz, write_npz, NpyArray, NpyData};
use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
use activetouch_perception::ClassGrid;

fn numpy_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok && std::env::var_os("ACTIVETOUCH_REQUIRE_NUMPY").is_some() {
        panic!("ACTIVETOUCH_REQUIRE_NUMPY is set but python3 cannot import numpy");
    }
    ok
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scripts")
        .join(name)
}

/// Writes a training and a test set of the same synthetic grid (see the validate test).
fn datasets(dir: &Path) -> (PathBuf, PathBuf) {
    let (train, test) = (dir.join("train.npz"), dir.join("test.npz"));
    // 9 locations × 8 angles; noisy enough that decisions take several taps and positions off
    // the centre are perceived worse, so active and passive differ
    let grid = ClassGrid::regular(0.0, 0.5, 9, 0.0, 45.0, 8).unwrap();
    let spec = |seed, taps_per_class| SyntheticSpec {
        n_samples: 8,
        n_dims: 6,
        taps_per_class,
        noise: 0.5,
        seed,
    };
    synthetic_dataset(&grid, &spec(1, 6))
        .unwrap()
        .save_npz(&train)
        .unwrap();
    synthetic_dataset(&grid, &spec(2, 4))
        .unwrap()
        .save_npz(&test)
        .unwrap();
    (train, test)
}

const SETTINGS: [&str; 4] = ["--bins", "12", "--epsilon", "0.3"];

#[test]
fn likelihood_agrees_with_numpy() {
    if !numpy_available() {
        eprintln!("SKIPPED likelihood_agrees_with_numpy: python3 with numpy is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (train, test) = datasets(dir.path());
    let (model, ours) = (dir.path().join("m.bin"), dir.path().join("ll.npz"));
    let mut args = vec!["train", "--data", s(&train), "--out", s(&model)];
    args.extend(SETTINGS);
    activetouch(&args);
    activetouch(&[
        "likelihood",
        "--model",
        s(&model),
        "--data",
        s(&test),
        "--out",
        s(&ours),
    ]);
    let compare_by = |method: &str, against: &Path| {
        Command::new("python3")
            .arg(script("numpy_likelihood.py"))
            .args(["--train", s(&train), "--test", s(&test)])
            .args(SETTINGS)
            .args(["--method", method])
            .arg("--out")
            .arg(dir.path().join("numpy.npz"))
            .arg("--compare")
            .arg(against)
            .output()
            .unwrap()
    };
    let compare = |against: &Path| compare_by("bincount", against);
    // both numpy formulations: per-tap histograms times the table, and the definition's
    // per-sample gather
    for method in ["bincount", "gather"] {
        let out = compare_by(method, &ours);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{method}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(&format!("numpy ({method})")), "{stdout}");
        assert!(
            stdout.contains("numpy.allclose: True"),
            "{method}: {stdout}"
        );
    }

    // one log-likelihood off by 1e-3 must be caught
    let mut arrays = read_npz(&ours).unwrap();
    let loglik = arrays.get_mut("loglik").unwrap();
    let NpyData::F64(values) = &mut loglik.data else {
        panic!("loglik must be float64")
    };
    values[17] += 1e-3;
    let wrong = dir.path().join("wrong.npz");
    let named: Vec<(&str, NpyArray)> = arrays
        .iter()
        .map(|(k, v)| (k.as_str(), v.clone()))
        .collect();
    write_npz(&wrong, &named).unwrap();
    let out = compare(&wrong);
    assert!(!out.status.success(), "a perturbed loglik passed");
    assert!(String::from_utf8_lossy(&out.stdout).contains("numpy.allclose: False"));
}

fn activetouch(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "activetouch {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn validate_agrees_with_the_numpy_monte_carlo() {
    if !numpy_available() {
        eprintln!("SKIPPED validate_agrees_with_the_numpy_monte_carlo: python3 with numpy is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (train, test) = datasets(dir.path());
    let model = dir.path().join("m.bin");
    let mut args = vec!["train", "--data", s(&train), "--out", s(&model)];
    args.extend(SETTINGS);
    activetouch(&args);

    let thresholds = "0.2,0.4,0.6,0.8";
    for mode in ["passive", "active"] {
        let ours = dir.path().join(format!("{mode}.json"));
        activetouch(&[
            "validate",
            "--model",
            s(&model),
            "--data",
            s(&test),
            "--mode",
            mode,
            "--thresholds",
            thresholds,
            "--iterations",
            "20000",
            "--seed",
            "11",
            "--out",
            s(&ours),
        ]);
        let compare = |against: &Path| {
            let mut py = Command::new("python3");
            py.arg(script("numpy_validate.py"))
                .args(["--train", s(&train), "--test", s(&test)])
                .args(SETTINGS)
                .args(["--mode", mode, "--thresholds", thresholds])
                .args(["--iterations", "8000", "--seed", "12"])
                .arg("--out")
                .arg(dir.path().join(format!("numpy-{mode}.json")))
                .arg("--compare")
                .arg(against);
            py.output().unwrap()
        };
        let out = compare(&ours);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{mode}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("standard errors"), "{stdout}");

        // the runs must be informative: several taps per decision at the high thresholds,
        // errors that fall as the threshold rises
        let result: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&ours).unwrap()).unwrap();
        let rows = result["results"].as_array().unwrap();
        let field = |i: usize, k: &str| rows[i][k].as_f64().unwrap();
        assert!(field(3, "mean_reaction_time_taps") > 3.0, "{result}");
        assert!(
            field(3, "mean_angle_error_deg") < field(0, "mean_angle_error_deg"),
            "{result}"
        );

        // a result 15 % slower to decide at one threshold is not the same validation
        let mut shifted = result.clone();
        let rt = field(2, "mean_reaction_time_taps");
        shifted["results"][2]["mean_reaction_time_taps"] = (rt * 1.15).into();
        let wrong = dir.path().join(format!("{mode}-shifted.json"));
        std::fs::write(&wrong, shifted.to_string()).unwrap();
        let out = compare(&wrong);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{mode}: a shifted result passed");
        assert!(
            stderr.contains("threshold 0.6") && stderr.contains("reaction_time_taps"),
            "{stderr}"
        );
    }
}
