//! Replays the fuzz targets of this crate's file decoders (`.npy`, `.npz`, model files) on
//! stable: seeds built here, the checked-in corpus and regressions, and mutations of them (see
//! `fuzz/replay.rs`); plus linear decoding time and hostile header sizes.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/model.rs"]
mod model_target;
#[path = "../../../fuzz/targets/npy.rs"]
mod npy_target;
#[path = "../../../fuzz/targets/npz.rs"]
mod npz_target;

use activetouch_perception::npy::{read_npz_from, write_npz, NpyArray, NpyData};
use activetouch_perception::{
    ClassGrid, Dataset, DatasetMetadata, HistogramConfig, HistogramModel, Tap,
};

fn npy_seeds() -> Vec<Vec<u8>> {
    let arrays = [
        NpyArray::new(
            vec![2, 3],
            NpyData::F32(vec![1.0, 2.0, 3.0, 4.0, 5.0, -6.5]),
        ),
        NpyArray::new(vec![3], NpyData::I32(vec![1, -2, 3])),
        NpyArray::new(vec![2], NpyData::I64(vec![7, -9])),
        NpyArray::new(vec![2, 2], NpyData::F64(vec![0.5, 1.5, -2.0, 1e300])),
        NpyArray::new(vec![0], NpyData::F64(vec![])),
        NpyArray::new(vec![], NpyData::Str("{\"sensor\": \"tactip\"}".into())),
        NpyArray::new(vec![4], NpyData::U8(vec![1, 2, 3, 255])),
    ];
    let mut seeds: Vec<Vec<u8>> = arrays.iter().map(NpyArray::to_npy_bytes).collect();
    // as numpy writes other dtypes and orders: the header text edited, the data as given
    let header = |descr: &str, fortran: bool, shape: &str, data: &[u8]| {
        let mut text = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + text.len() + 1) % 64 != 0 {
            text.push(' ');
        }
        text.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
        bytes.extend_from_slice(text.as_bytes());
        bytes.extend_from_slice(data);
        bytes
    };
    seeds.push(header("<f8", true, "(2, 3)", &[0u8; 48]));
    seeds.push(header(
        ">i2",
        false,
        "(4,)",
        &[0, 1, 0, 2, 0xFF, 0xFF, 0, 4],
    ));
    seeds.push(header("|i1", false, "(3,)", &[1, 0x80, 3]));
    seeds.push(header("<u8", false, "(1,)", &[1, 0, 0, 0, 0, 0, 0, 0]));
    seeds.push(header(
        "<U3",
        false,
        "()",
        &[b'a', 0, 0, 0, b'b', 0, 0, 0, 0, 0, 0, 0],
    ));
    seeds
}

fn tiny_model() -> HistogramModel {
    let grid = ClassGrid::new(vec![0.0, 1.0], vec![-5.0, 5.0]).unwrap();
    let taps = (0..4)
        .map(|i| Tap::new(2, 2, vec![i as f32, 0.5, 1.0 - i as f32, 2.0]).unwrap())
        .collect();
    let data = Dataset::new(
        grid,
        taps,
        vec![0, 0, 1, 1],
        vec![0, 1, 0, 1],
        DatasetMetadata::default(),
    )
    .unwrap();
    let config = HistogramConfig {
        n_bins: 5,
        epsilon: 0.5,
    };
    HistogramModel::train(&data, &config).unwrap()
}

fn npz_bytes(arrays: &[(&str, NpyArray)]) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.npz");
    write_npz(&path, arrays).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn npy_target_replays_its_corpus() {
    replay::replay("npy", npy_target::run, &npy_seeds());
}

#[test]
fn npz_target_replays_its_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.npz");
    let grid = ClassGrid::new(vec![0.0, 1.0], vec![0.0]).unwrap();
    let taps = vec![
        Tap::new(2, 1, vec![0.0, 0.1]).unwrap(),
        Tap::new(2, 1, vec![1.0, 0.9]).unwrap(),
    ];
    Dataset::new(
        grid,
        taps,
        vec![0, 1],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap()
    .save_npz(&path)
    .unwrap();
    let dataset = std::fs::read(&path).unwrap();
    let small = npz_bytes(&[
        ("a", NpyArray::new(vec![2], NpyData::I32(vec![1, 2]))),
        ("b", NpyArray::new(vec![], NpyData::Str("x".into()))),
    ]);
    replay::replay("npz", npz_target::run, &[dataset, small]);
}

#[test]
fn model_target_replays_its_corpus() {
    replay::replay(
        "model",
        model_target::run,
        &[tiny_model().to_bytes().unwrap()],
    );
}

/// A valid `.npy` of `n` float64 values in Fortran order (the reordering pass included).
fn npy_of(n: usize) -> Vec<u8> {
    let a = NpyArray::new(vec![n], NpyData::F64((0..n).map(|i| i as f64).collect()));
    a.to_npy_bytes()
}

#[test]
fn npy_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time("npy", npy_of, |b| {
        NpyArray::from_npy_bytes(b, "t").unwrap();
    });
}

#[test]
fn npz_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "npz",
        |n| {
            let entries: Vec<(String, NpyArray)> = (0..n / 64 + 1)
                .map(|i| {
                    (
                        format!("e{i}"),
                        NpyArray::new(vec![8], NpyData::F64(vec![i as f64; 8])),
                    )
                })
                .collect();
            let refs: Vec<(&str, NpyArray)> = entries
                .iter()
                .map(|(k, v)| (k.as_str(), v.clone()))
                .collect();
            npz_bytes(&refs)
        },
        |b| {
            read_npz_from(std::io::Cursor::new(b), "t").unwrap();
        },
    );
}

#[test]
fn model_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "model",
        |n| {
            let classes = (n / 64).max(2);
            let grid = ClassGrid::new((0..classes).map(|i| i as f64).collect(), vec![0.0]).unwrap();
            let taps = (0..classes)
                .map(|i| Tap::new(4, 4, vec![i as f32; 16]).unwrap())
                .collect();
            let data = Dataset::new(
                grid,
                taps,
                (0..classes).collect(),
                vec![0; classes],
                DatasetMetadata::default(),
            )
            .unwrap();
            let config = HistogramConfig {
                n_bins: 4,
                epsilon: 0.5,
            };
            HistogramModel::train(&data, &config)
                .unwrap()
                .to_bytes()
                .unwrap()
        },
        |b| {
            HistogramModel::from_bytes(b).unwrap();
        },
    );
}

/// Headers that declare arrays far larger than the file are refused before anything is
/// allocated for them (a refusal naming the sizes, not an out-of-memory abort).
#[test]
fn npy_headers_declaring_huge_arrays_are_refused() {
    for shape in [
        "(1000000000000,)",
        "(4294967296, 4294967296)",
        "(18446744073709551615,)",
    ] {
        let mut text = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
        text.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
        bytes.extend_from_slice(text.as_bytes());
        bytes.extend_from_slice(&[0u8; 64]);
        let err = NpyArray::from_npy_bytes(&bytes, "entry 'taps'").unwrap_err();
        assert!(
            err.contains("truncated data") || err.contains("too large"),
            "{shape}: {err}"
        );
    }
    let mut text =
        "{'descr': '<U4611686018427387904', 'fortran_order': False, 'shape': (), }".to_string();
    text.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
    bytes.extend_from_slice(text.as_bytes());
    let err = NpyArray::from_npy_bytes(&bytes, "entry 'metadata'").unwrap_err();
    assert!(err.contains("too wide"), "{err}");
}

/// A model payload declaring counts for far more classes than the file holds is refused
/// without allocating them.
#[test]
fn model_headers_declaring_huge_tables_are_refused() {
    let good = tiny_model().to_bytes().unwrap();
    // bincode varints: 0xFD introduces a u64; lengths of 2^40 elements anywhere in the payload
    for at in 12..good.len() {
        let mut bytes = good[..at].to_vec();
        bytes.push(0xFD);
        bytes.extend_from_slice(&(1u64 << 40).to_le_bytes());
        bytes.extend_from_slice(&good[at..]);
        assert!(HistogramModel::from_bytes(&bytes).is_err());
    }
}
