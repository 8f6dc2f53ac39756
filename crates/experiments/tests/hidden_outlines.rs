//! Outlines that are not in the repository: random smooth blobs generated here (a disk whose
//! radius varies with a few random harmonics), traced on the physics world by the simulated
//! TacTip (exploration settings, touch alone, g = 1) and the simulated iCub (angle/position
//! settings). Both must close the contour with a mean distance of the traced contour to the
//! true outline under 3 mm.

use activetouch_control::{EdgeServo, RunStatus};
use activetouch_experiments::{angle_position, common, exploration};
use activetouch_perception::HistogramModel;
use activetouch_rig::SimFollow;
use activetouch_sim::{EdgeSetup, Object};

/// A small deterministic generator (the outlines only need to be unlike anything stored).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A random star-shaped smooth outline: r(φ) = r0 (1 + Σ_k a_k cos(kφ + p_k)), k = 2..4, with
/// amplitudes small enough that the outline stays convex-ish (radius of curvature well above
/// the pads' footprints).
fn random_blob(rng: &mut Lcg, r0: f64) -> Object {
    let harmonics: Vec<(f64, f64, f64)> = (2..=4)
        .map(|k| {
            let a = 0.06 * rng.uniform() / (k as f64 - 1.0);
            (k as f64, a, 2.0 * std::f64::consts::PI * rng.uniform())
        })
        .collect();
    let n = 360;
    let mut v: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            let r = r0
                * (1.0
                    + harmonics
                        .iter()
                        .map(|(k, a, p)| a * (k * phi + p).cos())
                        .sum::<f64>());
            [r * phi.cos(), r * phi.sin()]
        })
        .collect();
    v.push(v[0]);
    Object::polygon(&v).expect("a valid random outline")
}

fn trace(
    setup: &EdgeSetup,
    model: &HistogramModel,
    tactip: bool,
    object: &Object,
    seed: u64,
) -> (RunStatus, f64) {
    let run = if tactip {
        let config = exploration::paper_config(setup);
        SimFollow::new(
            setup,
            model,
            object,
            &EdgeServo::paper(1.0),
            &config,
            seed + 1,
        )
        .run(None)
    } else {
        let config = angle_position::follow_config(setup);
        let policy = angle_position::follow_policy();
        SimFollow::new(setup, model, object, &policy, &config, seed + 1).run(None)
    }
    .unwrap();
    (
        run.status,
        run.summary.mean_position_error_mm.unwrap_or(f64::INFINITY),
    )
}

#[test]
fn random_outlines_are_traced_closed_by_the_tactip() {
    let mut rng = Lcg(0x7AC7_1900);
    let setup = EdgeSetup::tactip_edge();
    let model = common::train_edge(&setup, 9100).unwrap().model;
    for k in 0..2 {
        let r0 = 35.0 + 15.0 * rng.uniform();
        let blob = random_blob(&mut rng, r0);
        let (status, err) = trace(&setup, &model, true, &blob, 9110 + k);
        assert_eq!(status, RunStatus::Closed, "TacTip blob {k} (r0 {r0:.1} mm)");
        assert!(
            err < 3.0,
            "TacTip blob {k}: mean position error {err:.2} mm"
        );
    }
}

#[test]
fn random_outlines_are_traced_closed_by_the_icub() {
    let mut rng = Lcg(0x1C0B_2013);
    let setup = EdgeSetup::icub_edge();
    let model = common::train_edge(&setup, 9200).unwrap().model;
    for k in 0..2 {
        let r0 = 12.0 + 10.0 * rng.uniform();
        let blob = random_blob(&mut rng, r0);
        let (status, err) = trace(&setup, &model, false, &blob, 9210 + k);
        assert_eq!(status, RunStatus::Closed, "iCub blob {k} (r0 {r0:.1} mm)");
        assert!(err < 3.0, "iCub blob {k}: mean position error {err:.2} mm");
    }
}
