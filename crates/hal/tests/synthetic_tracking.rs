//! End-to-end tests on rendered frames with known pin positions: detection, identification and
//! tracking against the ground truth, and the bad-input paths.

use activetouch_devices::{Pose, TactileSensor, TapContext};
use activetouch_hal::tactip::{
    hex_lattice, render_frame, DetectorConfig, GrayFrame, MemorySource, PinDetector, PinReference,
    PinTracker, RenderConfig, TacTipSensor, TrackerConfig,
};
use activetouch_hal::HalError;

const N_FRAMES: usize = 16;

fn reference_pins() -> Vec<[f32; 2]> {
    // 331 pins on a 17 px pitch, slightly off the frame centre, like the real sensor.
    hex_lattice(10, 17.0, [322.3, 241.6])
}

/// Pin positions at frame `t` of a press: radial push from a contact point plus a shear.
fn pressed(pins: &[[f32; 2]], t: usize) -> Vec<[f32; 2]> {
    let s = (std::f32::consts::PI * t as f32 / (N_FRAMES - 1) as f32).sin();
    let c = [345.0f32, 228.0];
    pins.iter()
        .map(|p| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            let r = (dx * dx + dy * dy).sqrt().max(1e-3);
            let push = 4.5 * s * (-(r * r) / (2.0 * 60.0 * 60.0)).exp();
            [
                p[0] + push * dx / r + 1.3 * s,
                p[1] + push * dy / r - 0.7 * s,
            ]
        })
        .collect()
}

fn frames(config: &RenderConfig) -> (Vec<Vec<[f32; 2]>>, Vec<GrayFrame>) {
    let truth: Vec<Vec<[f32; 2]>> = (0..N_FRAMES)
        .map(|t| pressed(&reference_pins(), t))
        .collect();
    let frames = truth
        .iter()
        .enumerate()
        .map(|(t, pins)| render_frame(pins, config, 100 + t as u64).unwrap())
        .collect();
    (truth, frames)
}

fn errors(tracked: &[[f32; 2]], truth: &[[f32; 2]]) -> (f32, f32) {
    let e: Vec<f32> = tracked
        .iter()
        .zip(truth)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .collect();
    let rms = (e.iter().map(|v| v * v).sum::<f32>() / e.len() as f32).sqrt();
    (rms, e.iter().copied().fold(0.0, f32::max))
}

#[test]
fn tracking_rendered_press_meets_subpixel_budget() {
    let config = RenderConfig::default();
    let (truth, frames) = frames(&config);
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    let dome = det.find_dome(&frames[0]).unwrap();
    det.set_dome(Some(dome));
    let reference = PinReference::from_frame(&mut det, &frames[0], Some(331)).unwrap();
    let mut tracker = PinTracker::new(reference.clone(), TrackerConfig::default()).unwrap();
    // Identification: each reference pin is the rendered pin it is nearest to.
    let mut ids = Vec::new();
    for p in &reference.positions {
        let (k, _) = truth[0]
            .iter()
            .enumerate()
            .map(|(k, q)| (k, (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        ids.push(k);
    }
    let mut sorted = ids.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), 331, "identification is one-to-one");

    let mut worst = (0.0f32, 0.0f32);
    for (t, frame) in frames.iter().enumerate() {
        let pins = det.detect(frame).unwrap();
        let step = tracker.update(&pins).unwrap();
        assert_eq!(step.matched, 331, "frame {t}: {step:?}");
        let truth_in_ref_order: Vec<[f32; 2]> = ids.iter().map(|&k| truth[t][k]).collect();
        let (rms, max) = errors(tracker.positions(), &truth_in_ref_order);
        worst = (worst.0.max(rms), worst.1.max(max));
    }
    eprintln!(
        "tracking error on rendered frames: rms {:.3} px, max {:.3} px",
        worst.0, worst.1
    );
    // Budget for blur 1.2 px, noise σ 3, vignetting 0.25 (measured: rms 0.016, max 0.042 px).
    assert!(worst.0 < 0.05, "rms error {} px", worst.0);
    assert!(worst.1 < 0.15, "max error {} px", worst.1);
}

#[test]
fn sensor_records_a_tap_of_displacements() {
    let config = RenderConfig::default();
    let (truth, frames) = frames(&config);
    let reference_frame = render_frame(&reference_pins(), &config, 1).unwrap();
    let mut all = vec![reference_frame];
    all.extend(frames);
    let mut sensor = TacTipSensor::calibrate(
        MemorySource::new(all),
        DetectorConfig::default(),
        TrackerConfig::default(),
        Some(331),
    )
    .unwrap();
    assert_eq!(sensor.n_dims(), 662);
    let tap = sensor
        .record_tap(&TapContext {
            pose: Pose::identity(),
            n_samples: N_FRAMES,
        })
        .unwrap();
    assert_eq!((tap.n_samples(), tap.n_dims()), (N_FRAMES, 662));
    // The middle sample is the deepest press: the largest displacement is about 4.5 + shear.
    let mid = tap.sample(N_FRAMES / 2);
    let peak = mid
        .chunks(2)
        .map(|d| (d[0] * d[0] + d[1] * d[1]).sqrt())
        .fold(0.0f32, f32::max);
    let truth_peak = truth[N_FRAMES / 2]
        .iter()
        .zip(reference_pins())
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .fold(0.0f32, f32::max);
    assert!(
        (peak - truth_peak).abs() < 0.3,
        "peak {peak} vs truth {truth_peak}"
    );
    // The first and last samples are close to no contact.
    let first_max = tap.sample(0).iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(first_max < 0.3, "{first_max}");
    // The source is exhausted: the next tap fails with a clear error, no panic.
    let err = sensor
        .record_tap(&TapContext {
            pose: Pose::identity(),
            n_samples: 3,
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains("ended after 0 of 3"), "{err}");
}

#[test]
fn detection_survives_strong_vignetting_and_dim_light() {
    let config = RenderConfig {
        vignetting: 0.55,
        pin_level: 150.0,
        membrane_level: 30.0,
        background_level: 200.0,
        noise_sigma: 5.0,
        ..RenderConfig::default()
    };
    let frame = render_frame(&reference_pins(), &config, 3).unwrap();
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    assert_eq!(det.detect(&frame).unwrap().len(), 331);
}

#[test]
fn wrong_size_and_blank_frames_are_refused() {
    let config = RenderConfig::default();
    let reference_frame = render_frame(&reference_pins(), &config, 1).unwrap();
    let small = render_frame(
        &reference_pins(),
        &RenderConfig {
            width: 320,
            height: 240,
            ..config
        },
        1,
    )
    .unwrap();
    let blank = GrayFrame::filled(640, 480, 128).unwrap();
    let det = PinDetector::new(DetectorConfig::default()).unwrap();
    assert!(matches!(
        det.find_dome(&blank),
        Err(HalError::BlankFrame(_))
    ));

    let mut sensor = TacTipSensor::calibrate(
        MemorySource::new(vec![reference_frame]),
        DetectorConfig::default(),
        TrackerConfig::default(),
        Some(331),
    )
    .unwrap();
    let err = sensor.process_frame(&small).unwrap_err();
    assert!(matches!(err, HalError::FrameSize(_)), "{err}");
    assert!(err.to_string().contains("320 × 240"), "{err}");
    let err = sensor.process_frame(&blank).unwrap_err();
    assert!(matches!(err, HalError::BlankFrame(_)), "{err}");
    // A blank reference is refused too.
    assert!(TacTipSensor::calibrate(
        MemorySource::new(vec![blank]),
        DetectorConfig::default(),
        TrackerConfig::default(),
        None,
    )
    .is_err());
}

#[test]
fn pins_hidden_briefly_keep_position_and_lost_for_long_is_an_error() {
    let config = RenderConfig {
        noise_sigma: 1.0,
        ..RenderConfig::default()
    };
    let pins = reference_pins();
    let reference_frame = render_frame(&pins, &config, 1).unwrap();
    let hidden: Vec<[f32; 2]> = pins
        .iter()
        .enumerate()
        .filter(|(i, _)| i % 50 != 7)
        .map(|(_, p)| *p)
        .collect();
    let hidden_frame = render_frame(&hidden, &config, 2).unwrap();
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    det.set_dome(Some(det.find_dome(&reference_frame).unwrap()));
    let reference = PinReference::from_frame(&mut det, &reference_frame, Some(331)).unwrap();
    let mut tracker = PinTracker::new(
        reference,
        TrackerConfig {
            radius_px: None,
            max_lost_frames: 5,
        },
    )
    .unwrap();
    let n_hidden = 331 - hidden.len();
    for _ in 0..5 {
        let step = tracker.update(&det.detect(&hidden_frame).unwrap()).unwrap();
        assert_eq!(step.lost, n_hidden);
    }
    // Back in view: all matched again, lost counters reset.
    let step = tracker
        .update(&det.detect(&reference_frame).unwrap())
        .unwrap();
    assert_eq!(step.matched, 331);
    for _ in 0..5 {
        tracker.update(&det.detect(&hidden_frame).unwrap()).unwrap();
    }
    let err = tracker
        .update(&det.detect(&hidden_frame).unwrap())
        .unwrap_err();
    assert!(matches!(err, HalError::PinLost { frames: 6, .. }), "{err}");
}

#[test]
fn a_fixed_dome_on_a_smaller_frame_does_not_panic() {
    let config = RenderConfig::default();
    let frame = render_frame(&reference_pins(), &config, 1).unwrap();
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    det.set_dome(Some(det.find_dome(&frame).unwrap()));
    for (w, h) in [(100, 80), (1, 1), (640, 10), (10, 480)] {
        let small = GrayFrame::filled(w, h, 200).unwrap();
        assert!(det.detect(&small).unwrap().is_empty());
    }
    let cfg = DetectorConfig {
        background_window_px: 4,
        ..DetectorConfig::default()
    };
    assert!(PinDetector::new(cfg).is_err());
}
