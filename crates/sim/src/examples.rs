//! Example taps per sensor, like Fig. 5 of each paper, as data for the experiments crate to
//! plot: `(label, tap)` pairs.

use crate::rng::stream;
use crate::roller::offset_of_location_mm;
use crate::setup::{EdgeSetup, RollerSetup, SensorKind};
use crate::SimError;
use activetouch_perception::Tap;

const PURPOSE_EXAMPLES: u64 = 21;

/// Example taps for `sensor`:
/// - `tactip-edge`: edge at 0°, sensor at r = −10 (free space), −5, 0 (on the edge), +5, +9 mm;
/// - `icub-edge`: the paper's flat (on the object, location 17 mm), edge (9 mm) and air (0 mm)
///   taps at 0°, plus the edge at 90° and 180°;
/// - `tactip-roller`: increments at sweep locations 2, 10, 20, 35, 50, 60, 70 mm.
pub fn fig5_taps(sensor: SensorKind, seed: u64) -> Result<Vec<(String, Tap)>, SimError> {
    let mut out = Vec::new();
    match sensor {
        SensorKind::TactipEdge | SensorKind::IcubEdge => {
            let setup = if sensor == SensorKind::TactipEdge {
                EdgeSetup::tactip_edge()
            } else {
                EdgeSetup::icub_edge()
            };
            let cases: Vec<(String, f64, f64)> = if sensor == SensorKind::TactipEdge {
                [-10.0, -5.0, 0.0, 5.0, 9.0]
                    .iter()
                    .map(|&r| (format!("r = {r:+} mm, θ = 0°"), r, 0.0))
                    .collect()
            } else {
                vec![
                    ("flat (17 mm), 0°".into(), 17.0, 0.0),
                    ("edge (9 mm), 0°".into(), 9.0, 0.0),
                    ("air (0 mm), 0°".into(), 0.0, 0.0),
                    ("edge (9 mm), 90°".into(), 9.0, 90.0),
                    ("edge (9 mm), 180°".into(), 9.0, 180.0),
                ]
            };
            for (k, (label, loc, angle)) in cases.into_iter().enumerate() {
                let location = if sensor == SensorKind::TactipEdge {
                    setup.location_mm(loc)
                } else {
                    loc
                };
                let (object, pose) = setup.training_scene(location, angle)?;
                let mut rng = stream(seed, 0, PURPOSE_EXAMPLES, k as u64);
                let tap = setup.tap(
                    &object,
                    &pose,
                    setup.press_depth_mm(),
                    setup.n_samples(),
                    &mut rng,
                )?;
                out.push((label, tap));
            }
        }
        SensorKind::TactipRoller => {
            let setup = RollerSetup::tactip_roller();
            for (k, x) in [2.0, 10.0, 20.0, 35.0, 50.0, 60.0, 70.0]
                .into_iter()
                .enumerate()
            {
                let mut rng = stream(seed, 0, PURPOSE_EXAMPLES, k as u64);
                let tap = setup.sensor().increment(
                    offset_of_location_mm(x),
                    offset_of_location_mm(x + 0.1),
                    setup.depth_mm(),
                    setup.n_samples(),
                    &mut rng,
                )?;
                out.push((format!("location {x} mm"), tap));
            }
        }
    }
    Ok(out)
}

/// The roller's Fig. 5: the mean x/y displacement of every pin at every sweep location
/// (`stride`-th of the 800), as `(location_mm, mean per dim)`.
pub fn roller_sweep(seed: u64, stride: usize) -> Result<Vec<(f64, Vec<f32>)>, SimError> {
    let setup = RollerSetup::tactip_roller();
    let stride = stride.max(1);
    let grid = setup.grid().clone();
    let mut out = Vec::new();
    for (l, &x) in grid.locations_mm().iter().enumerate().step_by(stride) {
        let mut rng = stream(seed, 0, PURPOSE_EXAMPLES + 1, l as u64);
        let tap = setup.sensor().increment(
            offset_of_location_mm(x),
            offset_of_location_mm(x + 0.1),
            setup.depth_mm(),
            setup.n_samples(),
            &mut rng,
        )?;
        let n = tap.n_dims();
        let mut mean = vec![0.0f32; n];
        for j in 0..tap.n_samples() {
            for (m, v) in mean.iter_mut().zip(tap.sample(j)) {
                *m += v / tap.n_samples() as f32;
            }
        }
        out.push((x, mean));
    }
    Ok(out)
}
