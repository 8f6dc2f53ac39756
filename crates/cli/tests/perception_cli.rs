//! `activetouch train | likelihood | validate` end to end, and their refusal of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use activetouch_perception::npy::{read_npz, write_npz, NpyArray, NpyData};
use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
use activetouch_perception::{ClassGrid, Dataset, HistogramConfig, HistogramModel};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_activetouch"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "activetouch-perception-cli-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn grid() -> ClassGrid {
    ClassGrid::regular(0.0, 1.0, 5, 0.0, 60.0, 6).unwrap()
}

fn write_dataset(path: &Path, seed: u64) -> Dataset {
    let spec = SyntheticSpec {
        n_samples: 8,
        n_dims: 6,
        taps_per_class: 3,
        noise: 0.5,
        seed,
    };
    let d = synthetic_dataset(&grid(), &spec).unwrap();
    d.save_npz(path).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn assert_fails_with(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure, stderr: {stderr}");
    assert!(
        stderr.contains(needle),
        "stderr should mention {needle:?}: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn train_likelihood_validate_end_to_end() {
    let dir = scratch("e2e");
    let (train, test, model, ll, res) = (
        dir.join("train.npz"),
        dir.join("test.npz"),
        dir.join("m.bin"),
        dir.join("ll.npz"),
        dir.join("r.json"),
    );
    let train_data = write_dataset(&train, 1);
    let test_data = write_dataset(&test, 2);
    let out = run(&[
        "train",
        "--data",
        s(&train),
        "--bins",
        "20",
        "--epsilon",
        "0.5",
        "--out",
        s(&model),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = HistogramModel::load(&model).unwrap();
    assert_eq!((m.n_bins(), m.epsilon()), (20, 0.5));
    let lib = HistogramModel::train(
        &train_data,
        &HistogramConfig {
            n_bins: 20,
            epsilon: 0.5,
        },
    )
    .unwrap();

    let out = run(&[
        "likelihood",
        "--model",
        s(&model),
        "--data",
        s(&test),
        "--out",
        s(&ll),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let arrays = read_npz(&ll).unwrap();
    let loglik = &arrays["loglik"];
    assert_eq!(loglik.shape, vec![test_data.len(), 5, 6]);
    let NpyData::F64(values) = &loglik.data else {
        panic!("loglik must be float64")
    };
    for (i, tap) in test_data.taps().iter().enumerate() {
        let want = lib.log_likelihood(tap).unwrap();
        for (a, b) in want.iter().zip(&values[i * 30..(i + 1) * 30]) {
            assert!((a - b).abs() < 1e-9);
        }
    }
    assert_eq!(arrays["location_index"].shape, vec![test_data.len()]);
    assert!(matches!(arrays["identity_index"].data, NpyData::I32(_)));

    for mode in ["passive", "active", "infogain"] {
        let out = run(&[
            "validate",
            "--model",
            s(&model),
            "--data",
            s(&test),
            "--mode",
            mode,
            "--thresholds",
            "0.2,0.5,0.9",
            "--iterations",
            "200",
            "--seed",
            "4",
            "--out",
            s(&res),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
        let results = json["results"].as_array().unwrap();
        assert_eq!(results.len(), 3);
        assert_eq!(json["mode"], mode);
        for r in results {
            assert!(r["mean_angle_error_deg"].as_f64().unwrap() >= 0.0);
            assert!(r["mean_position_error_mm"].as_f64().unwrap() >= 0.0);
            assert!(r["mean_reaction_time_taps"].as_f64().unwrap() >= 1.0);
        }
        // higher thresholds need at least as many taps on average
        let rt: Vec<f64> = results
            .iter()
            .map(|r| r["mean_reaction_time_taps"].as_f64().unwrap())
            .collect();
        assert!(rt[2] >= rt[0], "{rt:?}");
    }
    let again = dir.join("r2.json");
    let first = std::fs::read_to_string(&res).unwrap();
    let out = run(&[
        "validate",
        "--model",
        s(&model),
        "--data",
        s(&test),
        "--mode",
        "infogain",
        "--thresholds",
        "0.2,0.5,0.9",
        "--iterations",
        "200",
        "--seed",
        "4",
        "--out",
        s(&again),
    ]);
    assert!(out.status.success());
    assert_eq!(
        first,
        std::fs::read_to_string(&again).unwrap(),
        "same seed, same result (infogain, the loop's last mode)"
    );
}

/// Writes a raw dataset npz with arbitrary contents (bypassing validation).
fn raw_npz(path: &Path, taps: Vec<f32>, shape: [usize; 3], loc: Vec<i32>, id: Vec<i32>) {
    write_npz(
        path,
        &[
            ("taps", NpyArray::new(shape.to_vec(), NpyData::F32(taps))),
            (
                "location_index",
                NpyArray::new(vec![loc.len()], NpyData::I32(loc)),
            ),
            (
                "identity_index",
                NpyArray::new(vec![id.len()], NpyData::I32(id)),
            ),
            (
                "locations_mm",
                NpyArray::new(vec![2], NpyData::F64(vec![0.0, 1.0])),
            ),
            (
                "identities_deg",
                NpyArray::new(vec![1], NpyData::F64(vec![0.0])),
            ),
        ],
    )
    .unwrap();
}

#[test]
fn bad_datasets_are_refused_with_a_message() {
    let dir = scratch("bad-data");
    let model = dir.join("m.bin");
    let train = |p: &Path| run(&["train", "--data", s(p), "--out", s(&model)]);

    let p = dir.join("nan.npz");
    raw_npz(
        &p,
        vec![0.0, f32::NAN, 1.0, 2.0],
        [2, 1, 2],
        vec![0, 1],
        vec![0, 0],
    );
    assert_fails_with(&train(&p), "not finite");

    let p = dir.join("shape.npz");
    raw_npz(&p, vec![0.0; 4], [2, 1, 2], vec![0, 1, 1], vec![0, 0]);
    assert_fails_with(&train(&p), "'location_index' must have shape [2]");

    let p = dir.join("label.npz");
    raw_npz(&p, vec![0.0; 4], [2, 1, 2], vec![0, 2], vec![0, 0]);
    assert_fails_with(&train(&p), "location_index 2 outside");

    let p = dir.join("empty-class.npz");
    raw_npz(&p, vec![0.0; 4], [2, 1, 2], vec![0, 0], vec![0, 0]);
    assert_fails_with(
        &train(&p),
        "class 1 (location 1 = 1 mm, identity 0 = 0 deg) has no training taps",
    );

    let p = dir.join("truncated.npz");
    write_dataset(&p, 1);
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 3]).unwrap();
    assert_fails_with(&train(&p), "truncated");

    assert_fails_with(&train(&dir.join("missing.npz")), "missing.npz");
}

#[test]
fn bad_models_and_arguments_are_refused() {
    let dir = scratch("bad-args");
    let (data, model) = (dir.join("d.npz"), dir.join("m.bin"));
    write_dataset(&data, 3);
    let out = run(&[
        "train",
        "--data",
        s(&data),
        "--bins",
        "0",
        "--out",
        s(&model),
    ]);
    assert_fails_with(&out, "--bins must be at least 1");
    let out = run(&[
        "train",
        "--data",
        s(&data),
        "--epsilon=-1",
        "--out",
        s(&model),
    ]);
    assert_fails_with(&out, "--epsilon");
    assert!(run(&["train", "--data", s(&data), "--out", s(&model)])
        .status
        .success());

    let validate = |m: &Path, th: &str| {
        run(&[
            "validate",
            "--model",
            s(m),
            "--data",
            s(&data),
            "--mode",
            "passive",
            "--thresholds",
            th,
            "--iterations",
            "10",
            "--seed",
            "1",
            "--out",
            s(&dir.join("r.json")),
        ])
    };
    assert_fails_with(&validate(&model, "0.5,1.5"), "1.5 is outside (0, 1]");
    assert_fails_with(&validate(&model, "0"), "0 is outside (0, 1]");
    assert_fails_with(&validate(&model, "abc"), "invalid value");
    let far_target = run(&[
        "validate",
        "--model",
        s(&model),
        "--data",
        s(&data),
        "--mode",
        "active",
        "--thresholds",
        "0.5",
        "--iterations",
        "10",
        "--target-location-mm",
        "1e9",
        "--seed",
        "1",
        "--out",
        s(&dir.join("r.json")),
    ]);
    assert_fails_with(&far_target, "off the grid's location axis");

    let not_model = dir.join("not-a-model.bin");
    std::fs::write(&not_model, b"hello, I am a text file").unwrap();
    assert_fails_with(
        &validate(&not_model, "0.5"),
        "not an activetouch histogram model",
    );
    assert_fails_with(
        &validate(&data, "0.5"),
        "not an activetouch histogram model",
    );

    let cut = dir.join("cut.bin");
    let bytes = std::fs::read(&model).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    assert_fails_with(&validate(&cut, "0.5"), "truncated");
    let out = run(&[
        "likelihood",
        "--model",
        s(&cut),
        "--data",
        s(&data),
        "--out",
        s(&dir.join("l.npz")),
    ]);
    assert_fails_with(&out, "cut.bin");
}
