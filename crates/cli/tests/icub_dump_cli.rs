//! `activetouch icub dump --candump`: a hand-written candump log (frames written from the
//! protocol notes, not by our encoder) becomes an `.npz` of readings; a log with no complete
//! reading, or nonsense options, is an error that writes nothing.

mod common;

use activetouch_perception::npy::read_npz;
use common::{fails, ok};

// Board 14, triangle 0 (id 0x4E0): three readings (head 0x40…, tail 0xC0…), a corrupt line.
const LOG: &str = "\
(100.000000) can0 4E0#40F0F5F5F5F5F5F5
(100.000400) can0 4E0#C0F5F5F5F5F50000
(100.020000) can0 4E0#40F0F5F5C8F5F5F5
(100.020400) can0 4E0#C0F5F5A0F5F50000
not a candump line
(100.040000) can0 4E0#40F0F5F5F5F5F5F5
(100.040400) can0 4E0#C0F5F5F5F5F50000
";

#[test]
fn a_candump_log_becomes_readings() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("tip.log"), LOG).unwrap();
    let dump = [
        "icub",
        "dump",
        "--candump",
        "tip.log",
        "--baseline-readings",
        "0",
        "--out",
        "tip.npz",
    ];
    let out = ok(dir, &dump);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("3 readings"), "{err}");
    assert!(err.contains("1 corrupt lines"), "{err}");
    let arrays = read_npz(&dir.join("tip.npz")).unwrap();
    assert_eq!(arrays["raw"].shape, vec![3, 12]);
    match &arrays["raw"].data {
        activetouch_perception::npy::NpyData::U8(raw) => {
            // second reading: taxel 3 at 0xC8, taxel 9 at 0xA0 (head bytes 1..8, tail bytes 1..6)
            assert_eq!((raw[12], raw[12 + 3], raw[12 + 9]), (0xF0, 0xC8, 0xA0));
        }
        other => panic!("raw is {other:?}"),
    }
}

#[test]
fn a_log_without_readings_or_bad_options_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // a head with no tail, and a frame of another message class
    std::fs::write(
        dir.join("none.log"),
        "(1.0) can0 4E0#40F0F5F5F5F5F5F5\n(1.1) can0 1E0#C0F5\n",
    )
    .unwrap();
    std::fs::write(dir.join("tip.log"), LOG).unwrap();
    for (args, needle) in [
        (
            &["icub", "dump", "--candump", "none.log", "--out", "x.npz"][..],
            "no complete fingertip reading",
        ),
        (
            &[
                "icub",
                "dump",
                "--candump",
                "tip.log",
                "--samples-per-tap",
                "0",
                "--out",
                "x.npz",
            ][..],
            "--samples-per-tap must be at least 1",
        ),
        (
            &[
                "icub",
                "dump",
                "--candump",
                "tip.log",
                "--board",
                "16",
                "--triangle",
                "0",
                "--out",
                "x.npz",
            ][..],
            "0..15",
        ),
    ] {
        fails(dir, args, needle);
        assert!(!dir.join("x.npz").exists(), "{args:?} wrote its output");
    }
}
