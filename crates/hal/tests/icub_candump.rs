//! The iCub fingertip driver on a hand-written candump log (frames written independently of the
//! encoder, from the protocol notes), including corrupt lines and bad frames.

use activetouch_devices::{Pose, TactileSensor, TapContext};
use activetouch_hal::icub::{dump, CandumpReplay, FingertipConfig, IcubFingertip};
use std::time::Duration;

// Board 14, triangle 0 (id 0x4E0); two idle readings (245 everywhere, taxel 0 at 240), then a
// press on taxels 3 and 9. A frame for triangle 1 (0x4E1), a head with DLC 3, a class-1 id, an
// orphan tail and two corrupt lines are mixed in.
const LOG: &str = "\
(100.000000) can0 4E0#40F0F5F5F5F5F5F5
(100.000400) can0 4E1#40010203040506FF
(100.000800) can0 4E0#C0F5F5F5F5F50000
(100.020000) can0 4E0#40F0F5F5F5F5F5F5
(100.020400) can0 4E0#C0F5F5F5F5F50000
(100.030000) can0 4E0#C0F5F5F5F5F50000
not a candump line
(100.040000) can0 4E0#40F0F5F5C8F5F5F5
(100.040400) can0 4E0#C0F5F5A0F5F58012
(100.050000) can0 4E0#40F0F5
(100.050100) can0 1E0#40F0F5F5F5F5F5F5
(100.050200) can0 4E0#40ZZ
(100.060000) can0 4E0#40F0F5F5F5F5F5F5
(100.060400) can0 4E0#C0F5F5F5F5F5
";

#[test]
fn fingertip_taps_from_a_recorded_log() {
    let replay = CandumpReplay::from_text("log", LOG);
    assert_eq!(replay.corrupt_lines(), 2);
    let mut tip = IcubFingertip::new(replay, FingertipConfig::default()).unwrap();
    tip.calibrate_baseline(2).unwrap();
    assert_eq!(tip.baseline().values[0], 15.0);
    assert_eq!(tip.baseline().values[1], 10.0);
    let tap = tip
        .record_tap(&TapContext {
            pose: Pose::identity(),
            n_samples: 2,
        })
        .unwrap();
    // Sample 0: taxel 3 raw 0xC8 = 200 → 255 − 200 − 10 = 45; taxel 9 raw 0xA0 = 160 → 85.
    assert_eq!(tap.sample(0)[3], 45.0);
    assert_eq!(tap.sample(0)[9], 85.0);
    assert_eq!(tap.sample(0)[0], 0.0);
    // Sample 1 is idle again, from an old 6-byte tail.
    assert!(tap.sample(1).iter().all(|&p| p == 0.0));
    let s = tip.stats();
    assert_eq!(s.readings, 4);
    assert_eq!(s.orphan_tails, 1);
    assert_eq!(s.invalid_frames, 2); // DLC-3 head and class-1 id
    assert_eq!(s.other_sources, 1);
}

#[test]
fn dump_keeps_diagnostics_and_counts_drops() {
    let mut replay = CandumpReplay::from_text("log", LOG);
    let d = dump(
        &mut replay,
        Some((14, 0)),
        None,
        Duration::from_millis(10),
        2,
    )
    .unwrap();
    assert_eq!(d.readings.len(), 4);
    let diag = d.readings[2].diagnostics.unwrap();
    // Byte 6 = 0x80, byte 7 = 0x12: mask 0x801 (taxels 11 and 0), flags 0x2 (not connected).
    assert_eq!(diag.out_of_range_mask, 0x801);
    assert!(diag.not_connected() && !diag.no_ack());
    assert_eq!(d.readings[3].diagnostics, None);
    assert_eq!(d.readings[2].timestamp_s, Some(100.0404));
    let arrays = d.npz_arrays(Some(2));
    let taps = arrays.iter().find(|(n, _)| *n == "taps").unwrap();
    assert_eq!(taps.1.shape, vec![2, 2, 12]);
}
