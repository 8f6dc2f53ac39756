//! Physics checks: taps come from contact geometry (curved edges and corners differ from straight
//! edges), datasets are deterministic per seed and independent of thread count, and the worlds
//! drive the device traits like hardware.

use activetouch_devices::{Pose, Robot, TactileSensor, TapContext, TapMotion, Tapper};
use activetouch_perception::{Dataset, Tap};
use activetouch_sim::icub::{IcubFingertip, IcubNoise};
use activetouch_sim::tactip::{TactipEdgeSensor, TactipNoise};
use activetouch_sim::*;
use rand::SeedableRng;

fn noiseless_tactip(object: &Object, pose: &PlanarPose) -> Tap {
    let s = TactipEdgeSensor::with_noise(TactipNoise::none());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    s.tap(object, pose, 3.0, 25, &mut rng).unwrap()
}

fn rms_diff(a: &Tap, b: &Tap) -> f64 {
    let n = a.values().len() as f64;
    (a.values()
        .iter()
        .zip(b.values())
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

fn max_diff(a: &Tap, b: &Tap) -> f64 {
    a.values()
        .iter()
        .zip(b.values())
        .map(|(x, y)| (x - y).abs() as f64)
        .fold(0.0, f64::max)
}

fn rms(a: &Tap) -> f64 {
    (a.values().iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / a.values().len() as f64).sqrt()
}

#[test]
fn curved_edges_and_corners_differ_from_straight_edges() {
    // Sensor 2 mm inside the edge at the "east" point of each shape, edge tangent along +y.
    let straight = Object::straight_edge([0.0, 0.0], 90.0).unwrap();
    let at = PlanarPose::new(-2.0, 0.0, 0.0);
    let base = noiseless_tactip(&straight, &at);
    let disk = Object::disk([-10.0, 0.0], 10.0).unwrap(); // 2 cm disk of the angle/position paper
    let curved = noiseless_tactip(&disk, &at);
    let square =
        Object::polygon(&[[-40.0, -40.0], [0.0, -40.0], [0.0, 0.0], [-40.0, 0.0]]).unwrap();
    let corner = noiseless_tactip(&square, &PlanarPose::new(-2.0, -2.0, 0.0));
    let big = Object::disk([-200.0, 0.0], 200.0).unwrap();
    let nearly_straight = noiseless_tactip(&big, &at);
    let tracking_noise = TactipNoise::calibrated().tracking_sd_mm;
    // Same (r, θ) class, but the contact differs: well above the pin-tracking noise.
    // (max over pins and frames; summed over the 6350 values of a tap the evidence is far larger)
    eprintln!(
        "peak |d|: straight {:.3} mm",
        max_diff(
            &base,
            &noiseless_tactip(&straight, &PlanarPose::new(-30.0, 0.0, 0.0))
        )
    );
    assert!(
        max_diff(&base, &curved) > 2.0 * tracking_noise,
        "{}",
        max_diff(&base, &curved)
    );
    assert!(
        max_diff(&base, &corner) > 2.0 * tracking_noise,
        "{}",
        max_diff(&base, &corner)
    );
    // A large radius converges to the straight edge.
    let (d_big, d_small) = (rms_diff(&base, &nearly_straight), rms_diff(&base, &curved));
    assert!(d_big < 0.2 * d_small, "{d_big} vs {d_small}");
    // And the contact changes the signal at all.
    assert!(base.values().iter().fold(0.0f32, |m, v| m.max(v.abs())) as f64 > 4.0 * tracking_noise);
    // The iCub fingertip sees the 2 cm disk differently too.
    let icub = IcubFingertip::with_noise(IcubNoise::none());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let a = icub.tap(&straight, &at, 3.0, 100, &mut rng).unwrap();
    let b = icub.tap(&disk, &at, 3.0, 100, &mut rng).unwrap();
    assert!(rms_diff(&a, &b) > 3.0, "{}", rms_diff(&a, &b));
}

#[test]
fn free_space_taps_are_noise_only() {
    let edge = Object::straight_edge([0.0, 0.0], 0.0).unwrap();
    let far = PlanarPose::new(0.0, -15.0, 0.0);
    assert!(rms(&noiseless_tactip(&edge, &far)) == 0.0);
    let on = PlanarPose::new(0.0, 15.0, 0.0);
    assert!(rms(&noiseless_tactip(&edge, &on)) > 0.05);
}

fn small(seed: u64, split: Split) -> GenerateOptions {
    GenerateOptions {
        n_angles: Some(3),
        location_stride: 4,
        repeats: Some(2),
        ..GenerateOptions::new(seed, split)
    }
}

fn bytes(data: &Dataset) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.npz");
    data.save_npz(&path).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn datasets_are_deterministic_and_thread_count_independent() {
    for kind in SensorKind::ALL {
        let mut opts = small(7, Split::Train);
        if kind == SensorKind::TactipRoller {
            opts.n_angles = None;
            opts.location_stride = 20;
        }
        let a = bytes(&generate(kind, &opts).unwrap());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = bytes(&pool.install(|| generate(kind, &opts).unwrap()));
        assert_eq!(a, b, "{kind}: same seed must give the same bytes");
        let test = bytes(
            &generate(
                kind,
                &GenerateOptions {
                    split: Split::Test,
                    ..opts
                },
            )
            .unwrap(),
        );
        assert_ne!(
            a, test,
            "{kind}: train and test must have independent noise"
        );
        let other = bytes(&generate(kind, &GenerateOptions { seed: 8, ..opts }).unwrap());
        assert_ne!(a, other, "{kind}: another seed gives other data");
    }
}

#[test]
fn dataset_shapes_and_labels_follow_the_papers() {
    let t = generate(
        SensorKind::TactipEdge,
        &GenerateOptions {
            repeats: Some(1),
            ..GenerateOptions::new(1, Split::Train)
        },
    )
    .unwrap();
    assert_eq!((t.grid().n_locations(), t.grid().n_identities()), (20, 18));
    assert_eq!((t.n_samples(), t.n_dims(), t.len()), (25, 254, 360));
    assert_eq!(t.grid().locations_mm()[10], 0.0);
    let i = generate(
        SensorKind::IcubEdge,
        &GenerateOptions {
            n_angles: Some(2),
            ..GenerateOptions::new(1, Split::Train)
        },
    )
    .unwrap();
    assert_eq!(
        (i.grid().n_locations(), i.n_samples(), i.n_dims(), i.len()),
        (18, 100, 12, 18 * 2 * 5)
    );
    let r = generate(
        SensorKind::TactipRoller,
        &GenerateOptions {
            location_stride: 10,
            ..GenerateOptions::new(1, Split::Train)
        },
    )
    .unwrap();
    assert_eq!(
        (r.grid().n_identities(), r.n_samples(), r.n_dims(), r.len()),
        (1, 15, 36, 80)
    );
    assert_eq!(r.metadata().sensor, "tactip-roller");
    // Bad options are refused with a message.
    let bad = GenerateOptions {
        repeats: Some(0),
        ..GenerateOptions::new(1, Split::Train)
    };
    assert!(generate(SensorKind::TactipEdge, &bad)
        .unwrap_err()
        .to_string()
        .contains("repeats"));
    let bad = GenerateOptions {
        n_angles: Some(0),
        ..GenerateOptions::new(1, Split::Train)
    };
    assert!(generate(SensorKind::IcubEdge, &bad).is_err());
    let bad = GenerateOptions {
        n_angles: Some(4),
        ..GenerateOptions::new(1, Split::Train)
    };
    assert!(generate(SensorKind::TactipRoller, &bad).is_err());
}

#[test]
fn training_scene_and_relative_pose_agree() {
    for setup in [EdgeSetup::tactip_edge(), EdgeSetup::icub_edge()] {
        for (l, &loc) in setup.grid().locations_mm().iter().enumerate().step_by(3) {
            for (i, &ang) in setup.grid().identities_deg().iter().enumerate().step_by(5) {
                let (object, pose) = setup.training_scene(loc, ang).unwrap();
                let rel = setup.relative(&object, &pose);
                assert_eq!(
                    setup.nearest_class(&rel),
                    (l, i),
                    "{:?} loc {loc} ang {ang}",
                    setup.kind()
                );
            }
        }
    }
}

#[test]
fn physics_world_drives_the_tapper_like_hardware() {
    let disk = Object::disk([0.0, 0.0], 40.0).unwrap();
    let quiet = EdgeSetup::tactip_edge_with(TactipEdgeSensor::with_noise(TactipNoise::none()));
    let world = SimWorld::physics_edge(quiet, disk, 5);
    let mut tapper = Tapper::new(world.robot(), world.sensor(), TapMotion::default()).unwrap();
    let on_edge = tapper.tap_at(40.0, 0.0).unwrap();
    assert_eq!((on_edge.n_samples(), on_edge.n_dims()), (25, 254));
    let rel = world.edge_relative().unwrap();
    assert!(rel.distance_mm.abs() < 1e-9);
    assert!((rel.edge_angle_deg - 90.0).abs() < 1e-9);
    let in_air = tapper.tap_at(70.0, 0.0).unwrap();
    let inside = tapper.tap_at(30.0, 0.0).unwrap();
    // Physics from the contact at the tapped pose (noise-free sensor here).
    assert_eq!(rms(&in_air), 0.0);
    assert!(rms(&on_edge) > 0.02 && rms(&inside) > rms(&on_edge));
    // Yawing the sensor rotates the edge angle in the sensor frame.
    world.teleport(PlanarPose::new(0.0, 40.0, 30.0).to_pose(5.0));
    let rel = world.edge_relative().unwrap();
    assert!((rel.edge_angle_deg - 150.0).abs() < 1e-6, "{rel:?}");
    // Robot noise: reported pose = command, true pose differs.
    let noisy = SimWorld::physics_edge(
        EdgeSetup::tactip_edge(),
        Object::disk([0.0, 0.0], 40.0).unwrap(),
        1,
    )
    .with_robot_noise(0.5);
    let mut robot = noisy.robot();
    robot
        .move_linear(&Pose::from_xyz_mm(10.0, 0.0, 5.0))
        .unwrap();
    assert_eq!(robot.pose().unwrap().position_mm.x, 10.0);
    assert!((noisy.true_pose().position_mm.x - 10.0).abs() > 1e-6);
    assert!(robot
        .move_linear(&Pose::from_xyz_mm(f64::NAN, 0.0, 0.0))
        .is_err());
    assert!(robot.move_joints(&[0.0; 6]).is_err());
}

/// The train/use depth mismatch: a world that presses the setup's offset deeper gives, tap for
/// tap, what the plain world gives when the robot itself goes that much deeper; following
/// worlds take the offset from the setup, while training data keep the taught depth.
#[test]
fn a_press_offset_is_the_same_as_pressing_deeper() {
    let disk = Object::disk([0.0, 0.0], 40.0).unwrap();
    let setup = EdgeSetup::tactip_edge();
    assert_eq!(
        setup.follow_depth_offset_mm(),
        activetouch_sim::setup::TACTIP_FOLLOW_DEPTH_OFFSET_MM
    );
    assert_eq!(EdgeSetup::icub_edge().follow_depth_offset_mm(), 0.0);
    let tap = |world: SimWorld, depth_mm: f64| {
        let mut robot = world.robot();
        robot
            .move_linear(&Pose::from_xyz_mm(38.0, 0.0, -depth_mm))
            .unwrap();
        let pose = robot.pose().unwrap();
        world
            .sensor()
            .record_tap(&TapContext {
                pose,
                n_samples: 25,
            })
            .unwrap()
    };
    let extra = setup.follow_depth_offset_mm();
    assert!(extra > 0.0);
    let offset = tap(
        SimWorld::physics_edge(setup.clone(), disk.clone(), 4).with_press_offset_mm(extra),
        3.0,
    );
    let deeper = tap(
        SimWorld::physics_edge(setup.clone(), disk.clone(), 4),
        3.0 + extra,
    );
    let following = tap(
        SimWorld::following_edge(setup.clone(), disk.clone(), 4),
        3.0,
    );
    assert_eq!(
        following, deeper,
        "a followed object is pressed the setup's offset deeper"
    );
    let taught = tap(SimWorld::physics_edge(setup, disk, 4), 3.0);
    assert_eq!(offset, deeper);
    assert!(
        rms(&offset) > rms(&taught),
        "a deeper press moves the pins further"
    );
}

#[test]
fn replay_world_draws_from_the_nearest_class() {
    let setup = EdgeSetup::tactip_edge();
    let test = generate(
        SensorKind::TactipEdge,
        &GenerateOptions {
            repeats: Some(1),
            ..GenerateOptions::new(3, Split::Test)
        },
    )
    .unwrap();
    let object = Object::disk([0.0, 0.0], 40.0).unwrap();
    let world = SimWorld::replay_edge(setup.clone(), object, test.clone(), 9).unwrap();
    let mut robot = world.robot();
    let mut sensor = world.sensor();
    // 3.2 mm inside the disk at its top: r = +3.2 → class 13 (3 mm); tangent 180° → class 9.
    robot
        .move_linear(&Pose::from_xyz_mm(0.0, 36.8, -3.0))
        .unwrap();
    let pose = robot.pose().unwrap();
    let tap = sensor
        .record_tap(&TapContext {
            pose,
            n_samples: 25,
        })
        .unwrap();
    let members = test.indices_of_class(13, 9);
    assert!(members.iter().any(|&k| test.taps()[k] == tap));
    // A dataset for another sensor is refused.
    let icub = generate(
        SensorKind::IcubEdge,
        &GenerateOptions {
            n_angles: Some(1),
            ..GenerateOptions::new(1, Split::Test)
        },
    )
    .unwrap();
    assert!(
        SimWorld::replay_edge(setup, Object::disk([0.0, 0.0], 40.0).unwrap(), icub, 1).is_err()
    );
}

#[test]
fn roller_world_rolls_the_cylinder_half_as_far() {
    let world = SimWorld::physics_roller(RollerSetup::tactip_roller(), 2);
    let mut robot = world.robot();
    let depth = activetouch_sim::roller::NOMINAL_DEPTH_MM;
    // Start at sweep location 0 (no contact), press, move to 35 mm: contact from 5 mm on.
    robot
        .move_linear(&Pose::from_xyz_mm(0.0, 0.0, -depth))
        .unwrap();
    assert!((world.roller_location_mm().unwrap() - 0.0).abs() < 1e-9);
    robot
        .move_linear(&Pose::from_xyz_mm(35.0, 0.0, -depth))
        .unwrap();
    assert!((world.roller_location_mm().unwrap() - 35.0).abs() < 0.1);
    assert!(world.roller_offset_mm().unwrap().abs() < 0.05);
    // Lifted moves do not roll: lifting, moving 5 mm and pressing changes the location by 10 mm.
    robot
        .move_linear(&Pose::from_xyz_mm(35.0, 0.0, 5.0))
        .unwrap();
    robot
        .move_linear(&Pose::from_xyz_mm(40.0, 0.0, 5.0))
        .unwrap();
    robot
        .move_linear(&Pose::from_xyz_mm(40.0, 0.0, -depth))
        .unwrap();
    assert!((world.roller_location_mm().unwrap() - 45.0).abs() < 0.1);
    let mut sensor = world.sensor();
    let pose = robot.pose().unwrap();
    let tap = sensor
        .record_tap(&TapContext {
            pose,
            n_samples: 15,
        })
        .unwrap();
    assert_eq!((tap.n_samples(), tap.n_dims()), (15, 36));
    world.disturb_roller_location_mm(-20.0);
    assert!((world.roller_location_mm().unwrap() - 25.0).abs() < 0.15);
}

/// The offline validation samples "from the test set ... according to the simulated location
/// of the sensor" (manipulation paper Sec. IV-C): a replay's sensor stops at the ends of the
/// recorded sweep and later moves carry on from there; the physics world has no such stop.
#[test]
fn replay_roller_stays_inside_the_recorded_sweep() {
    let setup = RollerSetup::tactip_roller();
    let options = GenerateOptions {
        location_stride: 10,
        ..GenerateOptions::new(5, Split::Test)
    };
    let test = generate_roller(&setup, &options).unwrap();
    let l = test.grid().locations_mm().to_vec();
    let (lo, hi) = (l[0], l[l.len() - 1]);
    let depth = activetouch_sim::roller::NOMINAL_DEPTH_MM;
    let replay = SimWorld::replay_roller(setup.clone(), test, 3).unwrap();
    let physics = SimWorld::physics_roller(setup, 3);
    for world in [&replay, &physics] {
        let mut robot = world.robot();
        robot
            .move_linear(&Pose::from_xyz_mm(2.0, 0.0, -depth))
            .unwrap();
        robot
            .move_linear(&Pose::from_xyz_mm(-8.0, 0.0, -depth))
            .unwrap();
    }
    assert!((physics.roller_location_mm().unwrap() - (-8.0)).abs() < 1e-9);
    assert!((replay.roller_location_mm().unwrap() - lo).abs() < 0.06);
    // The next +10 mm move starts from the end of the sweep, not from −8 mm.
    replay
        .robot()
        .move_linear(&Pose::from_xyz_mm(2.0, 0.0, -depth))
        .unwrap();
    assert!((replay.roller_location_mm().unwrap() - (lo + 10.0)).abs() < 0.06);
    // The same at the far end, past the rolling range (the location moves 1:1 there).
    let mut robot = replay.robot();
    for x in [40.0, 70.0, 80.0, 90.0] {
        robot
            .move_linear(&Pose::from_xyz_mm(x, 0.0, -depth))
            .unwrap();
    }
    assert!((replay.roller_location_mm().unwrap() - hi).abs() < 0.06);
    robot
        .move_linear(&Pose::from_xyz_mm(85.0, 0.0, -depth))
        .unwrap();
    assert!((replay.roller_location_mm().unwrap() - (hi - 5.0)).abs() < 0.06);
}

#[test]
fn fig5_examples_exist_for_every_sensor() {
    for kind in SensorKind::ALL {
        let taps = examples::fig5_taps(kind, 1).unwrap();
        assert!(taps.len() >= 5);
    }
    let sweep = examples::roller_sweep(1, 100).unwrap();
    assert_eq!(sweep.len(), 8);
}

#[test]
fn shape_fixtures_load_or_fail_with_a_clear_message() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/shapes");
    for good in [
        "square-40mm",
        "l-bracket",
        "disk-20mm",
        "disk-40mm",
        "ellipse",
        "rounded-rectangle",
        "tape-dispenser",
    ] {
        let o = Object::from_json_file(&dir.join(format!("{good}.json"))).unwrap();
        assert!(
            o.contains(nalgebra::Point2::new(1.0, 1.0)) || good == "l-bracket",
            "{good}"
        );
    }
    for (bad, needle) in [
        ("bad-open-polygon", "not closed"),
        ("bad-self-intersecting", "self-intersecting"),
        ("bad-metres", "millimetres"),
    ] {
        let e = Object::from_json_file(&dir.join(format!("{bad}.json")))
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle) && e.contains(bad), "{e}");
    }
    let e = Object::from_json_file(&dir.join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json"));
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Any pose near any disk gives a finite tap of the right shape, and the replayed class
        /// follows the (r, θ) convention: a step along θ + yaw + 90° increases r by the step.
        #[test]
        fn taps_are_finite_and_the_convention_holds(
            radius in 8.0f64..80.0,
            angle in 0.0f64..360.0,
            r in -12.0f64..-0.5,
            yaw in -180.0f64..180.0,
            step in 0.05f64..0.45,
            seed in 0u64..1000,
        ) {
            let disk = Object::disk([0.0, 0.0], radius).unwrap();
            let a = angle.to_radians();
            let d = radius - r; // distance from the centre (outside: r < 0)
            let pose = PlanarPose::new(d * a.cos(), d * a.sin(), yaw);
            let setup = EdgeSetup::tactip_edge();
            let rel = setup.relative(&disk, &pose);
            prop_assert!((rel.distance_mm - r).abs() < 1e-9);
            let dir = (rel.edge_angle_deg + yaw + 90.0).to_radians();
            let moved = PlanarPose::new(pose.x_mm + step * dir.cos(), pose.y_mm + step * dir.sin(), yaw);
            prop_assert!((setup.relative(&disk, &moved).distance_mm - (r + step)).abs() < 1e-9);
            let mut rng = activetouch_sim::rng::stream(seed, 0, 0, 0);
            let tap = setup.tap(&disk, &pose, 3.0, 20, &mut rng).unwrap();
            prop_assert_eq!((tap.n_samples(), tap.n_dims()), (20, 254));
            let icub = EdgeSetup::icub_edge();
            let tap = icub.tap(&disk, &pose, 3.0, 100, &mut rng).unwrap();
            prop_assert_eq!((tap.n_samples(), tap.n_dims()), (100, 12));
        }

        #[test]
        fn roller_location_and_offset_are_inverse(x in -10.0f64..90.0) {
            let u = activetouch_sim::roller::offset_of_location_mm(x);
            prop_assert!((activetouch_sim::roller::location_of_offset_mm(u) - x).abs() < 1e-9);
        }
    }
}
