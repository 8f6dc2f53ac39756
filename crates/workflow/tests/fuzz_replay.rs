//! Replays the fuzz targets of this crate's file decoders (TOML setups, the collection
//! journal) on stable: seeds made here and from `fixtures/setups/`, the checked-in corpus and
//! regressions, and mutations of them (see `fuzz/replay.rs`); plus linear decoding time.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/journal.rs"]
mod journal_target;
#[path = "../../../fuzz/targets/setup_toml.rs"]
mod setup_toml_target;

use activetouch_perception::Tap;
use activetouch_workflow::journal::{decode, Journal, JournalHeader, JournalRecord};
use activetouch_workflow::Setup;
use std::path::Path;

fn journal_bytes(n_records: usize) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("collect.journal");
    let header = JournalHeader {
        n_samples: 3,
        n_dims: 2,
        planned_taps: n_records as u64 + 1,
        setup_fingerprint: "0123456789abcdef".into(),
    };
    let (mut journal, _) = Journal::open_or_create(&path, &header).unwrap();
    for i in 0..n_records {
        journal
            .append(&JournalRecord {
                index: i as u64,
                location: (i % 5) as u32,
                identity: (i % 3) as u32,
                tap: Tap::new(3, 2, vec![i as f32, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap(),
            })
            .unwrap();
    }
    drop(journal);
    std::fs::read(path).unwrap()
}

fn setup_seeds() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/setups");
    let mut seeds: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    seeds.sort();
    assert!(!seeds.is_empty(), "no setups in {}", dir.display());
    seeds
}

#[test]
fn setup_toml_target_replays_its_corpus() {
    replay::replay("setup_toml", setup_toml_target::run, &setup_seeds());
}

#[test]
fn journal_target_replays_its_corpus() {
    let full = journal_bytes(3);
    let torn = full[..full.len() - 5].to_vec();
    replay::replay(
        "journal",
        journal_target::run,
        &[full, torn, journal_bytes(0)],
    );
}

#[test]
fn journal_decoding_time_is_linear_in_the_input() {
    let path = Path::new("t.journal");
    replay::assert_linear_time("journal", journal_bytes_fast, |b| {
        let (_, records, _) = decode(path, b).unwrap();
        assert!(!records.is_empty());
    });
}

/// A journal of `n` records built by repeating one record (no file sync per record).
fn journal_bytes_fast(n: usize) -> Vec<u8> {
    let two = journal_bytes(2);
    let one = journal_bytes(1);
    let record_len = two.len() - one.len();
    let (head, first) = one.split_at(one.len() - record_len);
    let mut bytes = head.to_vec();
    for i in 0..n as u64 {
        let mut record = first.to_vec();
        record[4..12].copy_from_slice(&i.to_le_bytes());
        let body_end = record.len() - 4;
        let crc = activetouch_workflow::journal::crc32(&record[4..body_end]);
        record[body_end..].copy_from_slice(&crc.to_le_bytes());
        bytes.extend(record);
    }
    bytes
}

#[test]
fn setup_parsing_time_is_linear_in_the_input() {
    let base = String::from_utf8(setup_seeds().remove(0)).unwrap();
    replay::assert_linear_time(
        "setup TOML",
        |n| {
            // a valid setup grown by comment lines, which the parser must still read
            let mut text = base.clone();
            for i in 0..n {
                text.push_str(&format!("# note {i}: the rig was recalibrated\n"));
            }
            text.into_bytes()
        },
        |b| {
            Setup::parse(std::str::from_utf8(b).unwrap(), "t.toml").unwrap();
        },
    );
}

/// A setup declaring a grid of 10¹¹ × 10¹¹ classes is refused by its sizes, before the grid is
/// built (it once aborted the process trying to allocate it).
#[test]
fn a_setup_declaring_a_huge_grid_is_refused_before_allocating() {
    let path = replay::fuzz_dir().join("regressions/setup_toml/huge-grid.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let err = Setup::parse(&text, "huge-grid.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("taps a collection can plan"), "{err}");
}

/// A journal header whose tap shape overflows the record size (`n_samples · n_dims · 4` past
/// `usize`) is refused as corrupt, without a record size computed or anything reserved for it.
#[test]
fn a_journal_header_declaring_a_huge_tap_shape_is_refused() {
    let json = format!(
        r#"{{"n_samples":{},"n_dims":4,"planned_taps":1,"setup_fingerprint":"0123456789abcdef"}}"#,
        usize::MAX / 2
    );
    let mut bytes = journal_bytes(0)[..8].to_vec();
    bytes.extend((json.len() as u32).to_le_bytes());
    bytes.extend(json.as_bytes());
    bytes.extend(activetouch_workflow::journal::crc32(json.as_bytes()).to_le_bytes());
    bytes.extend([0u8; 64]);
    let err = decode(Path::new("huge.journal"), &bytes)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("huge.journal")
            && err.contains("corrupt collection journal")
            && err.contains("tap shape too large"),
        "{err}"
    );
}
