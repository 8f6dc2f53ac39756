//! Dataset `.npz` round trip, bad-input refusal, and a check that plain `numpy.load` reads every
//! entry with the documented dtype and shape (skipped, with a printed reason, without numpy).

use std::process::Command;

use activetouch_perception::{ClassGrid, Dataset, DatasetMetadata, Tap};

fn small_dataset() -> Dataset {
    let grid = ClassGrid::regular(-2.0, 1.0, 3, 0.0, 90.0, 4).unwrap();
    let (mut taps, mut loc, mut id) = (vec![], vec![], vec![]);
    for l in 0..3 {
        for d in 0..4 {
            for r in 0..2 {
                let v: Vec<f32> = (0..5 * 7)
                    .map(|i| (l * 100 + d * 10 + r) as f32 + i as f32 * 0.25)
                    .collect();
                taps.push(Tap::new(5, 7, v).unwrap());
                loc.push(l);
                id.push(d);
            }
        }
    }
    let meta = DatasetMetadata {
        sensor: "test-sensor".into(),
        seed: Some(42),
        units: "px".into(),
        generator: "dataset_npz test".into(),
        extra: serde_json::json!({"split": "train"}),
    };
    Dataset::new(grid, taps, loc, id, meta).unwrap()
}

#[test]
fn round_trip_preserves_everything() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.npz");
    let d = small_dataset();
    d.save_npz(&path).unwrap();
    let e = Dataset::load_npz(&path).unwrap();
    assert_eq!(e.grid(), d.grid());
    assert_eq!(e.taps(), d.taps());
    assert_eq!(e.location_index(), d.location_index());
    assert_eq!(e.identity_index(), d.identity_index());
    assert_eq!(e.metadata(), d.metadata());
    assert_eq!(e.indices_of_class(1, 2), &[12, 13]);
}

#[test]
fn truncated_file_is_refused_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.npz");
    small_dataset().save_npz(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = Dataset::load_npz(&path).unwrap_err().to_string();
    assert!(e.contains("cut.npz"), "{e}");
    assert!(e.contains("truncated"), "{e}");
}

#[test]
fn construction_rejects_bad_labels_and_shapes() {
    let grid = ClassGrid::regular(0.0, 1.0, 2, 0.0, 1.0, 1).unwrap();
    let t = Tap::new(2, 2, vec![0.0; 4]).unwrap();
    let u = Tap::new(2, 3, vec![0.0; 6]).unwrap();
    let e = Dataset::new(
        grid.clone(),
        vec![t.clone()],
        vec![2],
        vec![0],
        Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("location_index 2 outside"), "{e}");
    let e = Dataset::new(
        grid.clone(),
        vec![t.clone(), u],
        vec![0, 1],
        vec![0, 0],
        Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("tap 1 has 2 samples × 3 dims"), "{e}");
    let e = Dataset::new(grid.clone(), vec![t], vec![0], vec![0], Default::default()).unwrap();
    let msg = e.require_every_class("training").unwrap_err().to_string();
    assert!(msg.contains("class 1 (location 1 = 1 mm"), "{msg}");
}

fn numpy_available() -> bool {
    Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn numpy_load_reads_every_entry() {
    if !numpy_available() {
        eprintln!("SKIPPED numpy_load_reads_every_entry: python3 with numpy is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.npz");
    small_dataset().save_npz(&path).unwrap();
    let script = r#"
import json, sys, numpy as np
f = np.load(sys.argv[1])
assert f["taps"].dtype == np.float32 and f["taps"].shape == (24, 5, 7), (f["taps"].dtype, f["taps"].shape)
assert f["location_index"].dtype == np.int32 and f["location_index"].shape == (24,)
assert f["identity_index"].dtype == np.int32 and f["identity_index"].shape == (24,)
assert f["locations_mm"].dtype == np.float64 and list(f["locations_mm"]) == [-2.0, -1.0, 0.0]
assert f["identities_deg"].dtype == np.float64 and list(f["identities_deg"]) == [0.0, 90.0, 180.0, 270.0]
assert f["taps"][13, 4, 6] == 100 + 20 + 1 + 34 * 0.25, f["taps"][13, 4, 6]
assert f["location_index"][13] == 1 and f["identity_index"][13] == 2
m = json.loads(str(f["metadata"]))
assert m["sensor"] == "test-sensor" and m["seed"] == 42 and m["extra"]["split"] == "train", m
# and a file numpy writes (int64 labels, compressed) loads in Rust
np.savez_compressed(sys.argv[2], taps=f["taps"].astype(np.float64), location_index=f["location_index"].astype(np.int64),
    identity_index=f["identity_index"].astype(np.int64), locations_mm=f["locations_mm"], identities_deg=f["identities_deg"],
    metadata=np.array(str(f["metadata"])))
print("ok")
"#;
    let out_path = dir.path().join("from_numpy.npz");
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&path)
        .arg(&out_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "numpy check failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let back = Dataset::load_npz(&out_path).unwrap();
    assert_eq!(back.taps(), small_dataset().taps());
    assert_eq!(back.metadata(), small_dataset().metadata());
}

/// A dataset whose taps are integers (sensor counts, as the iCub gives them) stored as uint8 /
/// int64 with uint8 labels, as numpy users save them without asking for float32.
#[test]
fn integer_taps_and_labels_load_as_the_float_dataset() {
    use activetouch_perception::npy::{write_npz, NpyArray, NpyData};
    let grid = ClassGrid::regular(0.0, 1.0, 2, 0.0, 90.0, 2).unwrap();
    let counts: Vec<u8> = (0..4 * 3 * 2).map(|i| (i * 7 % 256) as u8).collect();
    let taps: Vec<Tap> = counts
        .chunks(6)
        .map(|c| Tap::new(3, 2, c.iter().map(|&v| f32::from(v)).collect()).unwrap())
        .collect();
    let want = Dataset::new(
        grid.clone(),
        taps,
        vec![0, 0, 1, 1],
        vec![0, 1, 0, 1],
        DatasetMetadata::default(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let entries = |taps: NpyArray| {
        vec![
            ("taps", taps),
            (
                "location_index",
                NpyArray::new(vec![4], NpyData::U8(vec![0, 0, 1, 1])),
            ),
            (
                "identity_index",
                NpyArray::new(vec![4], NpyData::U8(vec![0, 1, 0, 1])),
            ),
            (
                "locations_mm",
                NpyArray::new(vec![2], NpyData::F64(grid.locations_mm().to_vec())),
            ),
            (
                "identities_deg",
                NpyArray::new(vec![2], NpyData::F64(grid.identities_deg().to_vec())),
            ),
        ]
    };
    let path = dir.path().join("u8.npz");
    write_npz(
        &path,
        &entries(NpyArray::new(vec![4, 3, 2], NpyData::U8(counts.clone()))),
    )
    .unwrap();
    let got = Dataset::load_npz(&path).unwrap();
    assert_eq!(got.taps(), want.taps());
    assert_eq!(got.location_index(), want.location_index());
    assert_eq!(got.identity_index(), want.identity_index());

    let mut wide: Vec<i64> = counts.iter().map(|&v| i64::from(v)).collect();
    let path = dir.path().join("i64.npz");
    write_npz(
        &path,
        &entries(NpyArray::new(vec![4, 3, 2], NpyData::I64(wide.clone()))),
    )
    .unwrap();
    assert_eq!(Dataset::load_npz(&path).unwrap().taps(), want.taps());
    wide[5] = 1 << 25; // float32 would round it
    write_npz(
        &path,
        &entries(NpyArray::new(vec![4, 3, 2], NpyData::I64(wide))),
    )
    .unwrap();
    let e = Dataset::load_npz(&path).unwrap_err().to_string();
    assert!(e.contains("does not fit float32 exactly"), "{e}");
}
