//! The independent numpy implementation `scripts/numpy_likelihood.py` (f64 throughout) must agree
//! with this crate's single-tap and batch likelihoods within `numpy.allclose`'s default tolerances
//! and the model's documented tolerance (skipped, with a printed reason, without numpy — unless
//! `ACTIVETOUCH_REQUIRE_NUMPY=1`, as `.ci/run` sets, which makes a missing numpy a failure).

use std::path::Path;
use std::process::Command;

use activetouch_perception::npy::{read_npz, NpyData};
use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
use activetouch_perception::{ClassGrid, HistogramConfig, HistogramModel};

#[test]
fn numpy_implementation_agrees() {
    let numpy = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !numpy && std::env::var_os("ACTIVETOUCH_REQUIRE_NUMPY").is_some() {
        panic!("ACTIVETOUCH_REQUIRE_NUMPY is set but python3 cannot import numpy");
    }
    if !numpy {
        eprintln!("SKIPPED numpy_implementation_agrees: python3 with numpy is not available");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/numpy_likelihood.py");
    let dir = tempfile::tempdir().unwrap();
    let grid = ClassGrid::regular(0.0, 0.5, 7, 0.0, 45.0, 8).unwrap();
    let spec = |seed| SyntheticSpec {
        n_samples: 9,
        n_dims: 11,
        taps_per_class: 3,
        noise: 0.4,
        seed,
    };
    let train = synthetic_dataset(&grid, &spec(1)).unwrap();
    // the test set reaches outside the training range on purpose (clamped bins)
    let test = synthetic_dataset(
        &grid,
        &SyntheticSpec {
            noise: 0.9,
            ..spec(2)
        },
    )
    .unwrap();
    let (tr, te, out) = (
        dir.path().join("tr.npz"),
        dir.path().join("te.npz"),
        dir.path().join("ll.npz"),
    );
    train.save_npz(&tr).unwrap();
    test.save_npz(&te).unwrap();
    let run = Command::new("python3")
        .arg(&script)
        .args(["--bins", "37", "--epsilon", "0.2", "--train"])
        .arg(&tr)
        .arg("--test")
        .arg(&te)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let arrays = read_npz(&out).unwrap();
    let NpyData::F64(np_ll) = &arrays["loglik"].data else {
        panic!("loglik dtype")
    };
    assert_eq!(arrays["loglik"].shape, vec![test.len(), 7, 8]);
    let m = HistogramModel::train(
        &train,
        &HistogramConfig {
            n_bins: 37,
            epsilon: 0.2,
        },
    )
    .unwrap();
    let batch = m.log_likelihood_batch_matmul(test.taps()).unwrap();
    let mut worst: f64 = 0.0;
    for (i, tap) in test.taps().iter().enumerate() {
        let single = m.log_likelihood(tap).unwrap();
        for c in 0..grid.n_classes() {
            let n = np_ll[i * grid.n_classes() + c];
            for r in [single[c], batch[i * grid.n_classes() + c]] {
                worst = worst.max((r - n).abs());
                // numpy.allclose(rust, numpy) with its default rtol 1e-5, atol 1e-8
                assert!(
                    (r - n).abs() <= 1e-8 + 1e-5 * n.abs(),
                    "tap {i} class {c}: {r} vs {n}"
                );
            }
        }
    }
    // the f32 tables' documented bound against the f64 definition
    assert!(
        worst <= m.tolerance(),
        "max |rust − numpy| = {worst} > {}",
        m.tolerance()
    );
}
