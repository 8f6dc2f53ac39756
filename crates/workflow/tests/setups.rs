//! Every example setup in `fixtures/setups/` parses and validates; bad setups are refused with an
//! error that names the key.

use activetouch_workflow::{plan, rig_pose, Setup};
use std::path::PathBuf;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/setups")
}

#[test]
fn every_example_setup_parses() {
    let mut seen = 0;
    for entry in std::fs::read_dir(fixtures()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let setup = Setup::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let grid = setup.class_grid().unwrap();
            assert_eq!(
                plan(&setup).len(),
                grid.n_classes() * setup.grid.repeats,
                "{}",
                path.display()
            );
            seen += 1;
        }
    }
    assert!(seen >= 4, "expected the example setups, found {seen}");
}

fn base() -> String {
    std::fs::read_to_string(fixtures().join("tactip-exploration-sim.toml")).unwrap()
}

fn error_of(text: &str) -> String {
    Setup::parse(text, "test.toml").unwrap_err().to_string()
}

#[test]
fn unknown_keys_are_named() {
    let text = base().replace("[tap]", "[tap]\nfrobnicate = 3");
    let message = error_of(&text);
    assert!(message.contains("frobnicate"), "{message}");
}

#[test]
fn invalid_values_name_their_key() {
    let cases = [
        ("count = 20", "count = 0", "grid.locations.count"),
        ("repeats = 5", "repeats = 0", "grid.repeats"),
        ("max_step_mm = 60", "max_step_mm = -1", "robot.safety"),
        ("n_samples = 25", "n_samples = 0", "tap"),
        (
            "intrinsics = \"kinect2\"",
            "intrinsics = \"kinect1\"",
            "camera.intrinsics",
        ),
        (
            "linear_mm_s = 20",
            "linear_mm_s = 80",
            "robot.speed.linear_mm_s",
        ),
    ];
    for (from, to, key) in cases {
        let text = base().replacen(from, to, 1);
        assert_ne!(text, base(), "{from} not in the fixture");
        let message = error_of(&text);
        assert!(message.contains(key), "expected `{key}` in: {message}");
    }
}

#[test]
fn hardware_robots_need_an_address() {
    let text = base().replace("kind = \"sim\"", "kind = \"rapid\"");
    assert!(error_of(&text).contains("robot.address"));
}

#[test]
fn plan_follows_the_papers_order_and_substeps_span_the_class() {
    let path = fixtures().join("icub-angle-position-sim.toml");
    let setup = Setup::load(&path).unwrap();
    let taps = plan(&setup);
    // First angle's whole sweep comes first, five taps per 1 mm class at 0.2 mm sub-steps.
    assert!(taps[..18 * 5].iter().all(|t| t.identity == 0));
    let first: Vec<f64> = taps[..5].iter().map(|t| t.radial_mm).collect();
    for (k, r) in first.iter().enumerate() {
        assert!((r - (-0.4 + 0.2 * k as f64)).abs() < 1e-9, "{first:?}");
    }
    assert!(taps.iter().enumerate().all(|(i, t)| t.index == i as u64));
    // Rig pose: displaced along the edge normal (+y by default) from the on-edge location 9 mm,
    // rotated by −angle.
    let t = taps[5 * 18 * 3 + 7];
    let pose = rig_pose(&setup, &t);
    assert!(pose.position_mm.x.abs() < 1e-9);
    assert!((pose.position_mm.y - (t.radial_mm - 9.0)).abs() < 1e-9);
    let (_, _, yaw) = pose.orientation.euler_angles();
    assert!((yaw.to_degrees() + t.angle_deg).abs() < 1e-9);
}

#[test]
fn a_file_of_command_tables_alone_is_told_what_a_setup_is() {
    let e = error_of("[validate]\nthresholds = [0.5]\n");
    assert!(e.contains("missing field `robot`"), "{e}");
    assert!(e.contains("a setup describes the whole rig"), "{e}");
    assert!(e.contains("fixtures/setups/"), "{e}");
}

#[test]
fn robot_urls_come_from_the_kind_and_the_address() {
    let url_of = |kind: &str, address: &str| {
        let text = base().replacen(
            "kind = \"sim\"",
            &format!("kind = \"{kind}\"\naddress = \"{address}\""),
            1,
        );
        Setup::parse(&text, "test.toml").unwrap().robot.url()
    };
    assert_eq!(
        url_of("egm", "0.0.0.0:6510").as_deref(),
        Some("egm://0.0.0.0:6510")
    );
    assert_eq!(
        url_of("rapid", "192.168.125.1:5000").as_deref(),
        Some("rapid://192.168.125.1:5000")
    );
    // a whole URL is kept, with its options
    assert_eq!(
        url_of("egm", "egm://0.0.0.0:6510?realtime=80").as_deref(),
        Some("egm://0.0.0.0:6510?realtime=80")
    );
    assert_eq!(
        Setup::parse(&base(), "test.toml").unwrap().robot.url(),
        None
    );
}
