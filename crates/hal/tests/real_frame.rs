//! Pin detection on a real TacTip frame (331 pins), read from the shared fixtures.
//! The file is not part of the project; the test says so and passes when it is absent.

use activetouch_hal::tactip::{
    nearest_neighbour_distances, DetectorConfig, GrayFrame, PinDetector, PinReference, PinTracker,
    TrackerConfig,
};
use std::path::PathBuf;

fn real_frame() -> Option<GrayFrame> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/fixtures/real/tactip-331-raw.png");
    if !path.exists() {
        eprintln!(
            "SKIPPED: the real TacTip frame is not at {} (it lives in the shared fixtures, outside the project)",
            path.display()
        );
        return None;
    }
    Some(GrayFrame::load_png(&path).expect("the real frame loads"))
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

#[test]
fn all_331_pins_are_found_and_nothing_else() {
    let Some(frame) = real_frame() else { return };
    assert_eq!((frame.width(), frame.height()), (640, 480));
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    let dome = det.find_dome(&frame).unwrap();
    // The dome spans about x 95..512, y 45..468 in this frame.
    assert!((dome.center_x - 303.0).abs() < 8.0, "{dome:?}");
    assert!((dome.center_y - 256.0).abs() < 8.0, "{dome:?}");
    assert!((dome.radius_px - 210.0).abs() < 12.0, "{dome:?}");
    let pins = det.detect(&frame).unwrap();
    assert_eq!(pins.len(), 331);

    // A plausible lattice: every pin has a neighbour at about the pitch, none is a duplicate
    // and none is isolated (a glint or speck would be).
    let points: Vec<[f32; 2]> = pins.iter().map(|p| [p.x, p.y]).collect();
    let nn = nearest_neighbour_distances(&points);
    let pitch = median(nn.clone());
    assert!((12.0..22.0).contains(&pitch), "pitch {pitch}");
    for (p, d) in points.iter().zip(&nn) {
        assert!(
            *d > 0.6 * pitch && *d < 1.4 * pitch,
            "pin at ({:.1}, {:.1}) has its nearest neighbour at {d:.1} px (pitch {pitch:.1})",
            p[0],
            p[1]
        );
    }
    // Each pin of a hexagonal lattice has ≥ 2 neighbours within 1.5 pitches (6 inside).
    for p in &points {
        let close = points
            .iter()
            .filter(|q| {
                let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
                d > 0.0 && d < 1.5 * pitch
            })
            .count();
        assert!(close >= 2, "pin at {p:?} has only {close} neighbours");
    }
    // Every pin is inside the dome, none out on the rim.
    for p in &pins {
        assert!(dome.contains(p.x, p.y, 0.1), "{p:?} is on the rim");
    }
}

#[test]
fn centroids_are_stable_under_noise_and_illumination_change() {
    let Some(frame) = real_frame() else { return };
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    let reference = PinReference::from_frame(&mut det, &frame, Some(331)).unwrap();
    // Darker, with a left-to-right illumination gradient and deterministic pseudo-noise.
    let (w, h) = (frame.width(), frame.height());
    let mut pixels = frame.pixels().to_vec();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let gain = 0.65 + 0.3 * x as f32 / w as f32;
            let noise = ((i.wrapping_mul(2654435761) >> 7) % 7) as f32 - 3.0;
            pixels[i] = (pixels[i] as f32 * gain + noise).clamp(0.0, 255.0) as u8;
        }
    }
    let dimmed = GrayFrame::new(w, h, pixels).unwrap();
    let pins = det.detect(&dimmed).unwrap();
    assert_eq!(pins.len(), 331);
    let mut tracker = PinTracker::new(reference.clone(), TrackerConfig::default()).unwrap();
    let step = tracker.update(&pins).unwrap();
    assert_eq!(step.matched, 331);
    let max_shift = tracker
        .displacements()
        .chunks(2)
        .map(|d| (d[0] * d[0] + d[1] * d[1]).sqrt())
        .fold(0.0f32, f32::max);
    assert!(max_shift < 0.5, "centroids moved by up to {max_shift} px");
}

#[test]
fn wrong_expected_count_is_a_clear_error() {
    let Some(frame) = real_frame() else { return };
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    let err = PinReference::from_frame(&mut det, &frame, Some(127))
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected 127") && err.contains("331"), "{err}");
}
