//! The rig layer from the command line: one setup drives `follow`, `collect` and `manipulate`
//! (in simulation and against `activetouch abb serve` over RAPID and EGM), setup tables take
//! every flag (`seed` included) with typed errors, exit codes match the run manifests, and the
//! messages name what is wrong.

mod common;

use common::{activetouch, bin, fails, free_udp_port, ok, spawn_ready, KillOnDrop};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/setups")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The simulated TacTip rig with a `[follow]` table that holds `seed` and other flags.
const SIM_SETUP: &str = r#"
seed = 9
[robot]
kind = "sim"
[robot.safety]
min_mm = [-40, -40, -10]
max_mm = [40, 40, 30]
z_floor_mm = -8
max_step_mm = 60
max_rotation_deg = 360
max_linear_speed_mm_s = 50
max_angular_speed_deg_s = 360
allow_frame_changes = true
[sensor]
kind = "tactip-edge"
[grid]
locations = { start_mm = -10, step_mm = 1, count = 20 }
identities = { start_deg = 0, step_deg = 20, count = 18 }
[follow]
object = "disk:radius=20"
seed = 4
max_taps = 400
gain = 1.0
"#;

#[test]
fn a_setup_table_takes_seed_and_any_flag_and_the_command_line_wins() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("rig.toml"), SIM_SETUP).unwrap();
    ok(d, &["follow", "--setup", "rig.toml", "--out", "a.json"]);
    let a = json(&d.join("a.json"));
    assert_eq!(a["seed"], 4, "the table's seed beats the setup's");
    assert_eq!(a["config"]["max_taps"], 400);
    ok(
        d,
        &[
            "follow",
            "--setup",
            "rig.toml",
            "--seed",
            "2",
            "--max-taps",
            "300",
            "--out",
            "b.json",
        ],
    );
    let b = json(&d.join("b.json"));
    assert_eq!(b["seed"], 2);
    assert_eq!(b["config"]["max_taps"], 300);
    assert_eq!(b["object"], a["object"]);
}

#[test]
fn typos_and_wrong_types_in_a_setup_table_name_file_table_key_and_accepted_keys() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("typo.toml"),
        SIM_SETUP.replace("gain = 1.0", "epsilno = 3"),
    )
    .unwrap();
    let out = fails(
        d,
        &["follow", "--setup", "typo.toml", "--out", "x.json"],
        "typo.toml: [follow] `epsilno`: unknown key",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("max_taps") && err.contains("sigma"), "{err}");
    assert_eq!(out.status.code(), Some(2));
    std::fs::write(
        d.join("type.toml"),
        SIM_SETUP.replace("gain = 1.0", "gain = \"high\""),
    )
    .unwrap();
    fails(
        d,
        &["follow", "--setup", "type.toml", "--out", "x.json"],
        "type.toml: [follow] `gain`",
    );
    std::fs::write(
        d.join("collect.toml"),
        format!("{SIM_SETUP}\n[collect]\nmax_tap = 3\n"),
    )
    .unwrap();
    fails(
        d,
        &["collect", "--setup", "collect.toml", "--out", "c"],
        "[collect] `max_tap`: unknown key",
    );
}

#[test]
fn flags_parse_as_documented_and_bad_values_reach_their_checks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let disk = ["follow", "--object", "disk:radius=20"];
    fn with<'a>(disk: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [disk, extra, &["--out", "x.json"]].concat()
    }
    let with = |extra: &[&'static str]| with(&disk, extra);
    fails(
        d,
        &with(&["--sigma", "-1", "--vision", "sim"]),
        "--sigma must be a positive number, got -1",
    );
    fails(
        d,
        &with(&["--gain", "-2"]),
        "--gain must be a positive number, got -2",
    );
    fails(
        d,
        &["follow", "--object", "blob", "--out", "x.json"],
        "disk:radius=20, ellipse:a=40,b=25",
    );
    fails(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20,radus=30",
            "--out",
            "x.json",
        ],
        "unknown key `radus`",
    );
    fails(
        d,
        &[
            "follow",
            "--object",
            "ellipse:a=40,b=25,c=3",
            "--out",
            "x.json",
        ],
        "unknown key `c`",
    );
    // The form --help and docs/hardware.md give parses (the robot URL is refused later).
    fails(
        d,
        &with(&[
            "--work-object-mm",
            "400,0,100",
            "--robot",
            "rapid://127.0.0.1:99999",
        ]),
        "port `99999` is not a port number",
    );
    fails(d, &with(&["--work-object-mm", "400,0"]), "expected `x,y,z`");
    fails(
        d,
        &["manipulate", "--alpha", "-0.5", "--out", "x.json"],
        "--alpha must be in [0, 1], got -0.5",
    );
}

#[test]
fn help_describes_every_flag_and_shows_examples() {
    for command in ["follow", "manipulate", "collect"] {
        let out = Command::new(bin())
            .args([command, "--help"])
            .output()
            .unwrap();
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            help.contains("Examples:\n  activetouch "),
            "{command}: {help}"
        );
        let lines: Vec<&str> = help.lines().collect();
        for (k, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            if !t.starts_with("--") || t.starts_with("--help") || t.starts_with("--version") {
                continue;
            }
            // `--flag <X>  text`, or the text on the next line.
            let described = t
                .split_once("  ")
                .is_some_and(|(_, text)| !text.trim().is_empty())
                || lines
                    .get(k + 1)
                    .is_some_and(|n| n.starts_with("          "));
            assert!(described, "{command}: `{t}` has no description");
        }
        assert!(help.contains("--setup"), "{command} honours --setup");
    }
    let out = Command::new(bin())
        .args(["simulate", "--help"])
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&out.stdout).contains("--setup"));
}

#[test]
fn a_lost_run_exits_3_with_status_lost_and_run_dirs_offer_force() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // One tap cannot close a contour: the budget is spent.
    let lost = [
        "--run-dir",
        "runs/a",
        "follow",
        "--object",
        "disk:radius=20",
        "--max-taps",
        "1",
    ];
    let out = activetouch(d, &lost);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest = json(&d.join("runs/a/manifest.json"));
    assert_eq!(manifest["config"]["status"], "lost");
    assert_eq!(json(&d.join("runs/a/run.json"))["status"], "budget");
    // The failed run blocks a retry with a way forward; --force replaces it.
    let out = activetouch(d, &lost);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--force") && err.contains("new directory"),
        "{err}"
    );
    let ok_run = [
        "--run-dir",
        "runs/a",
        "--force",
        "follow",
        "--object",
        "disk:radius=20",
    ];
    ok(d, &ok_run);
    assert_eq!(
        json(&d.join("runs/a/manifest.json"))["config"]["status"],
        "ok"
    );
    // A successful run is never replaced, --force or not.
    let out = activetouch(d, &ok_run);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("which is kept"));
}

/// `abb serve` with a RAPID server on a free port and EGM sent to `egm_port`, 100× faster than
/// real time; returns it and the RAPID address once ready.
fn serve(egm_port: u16) -> (KillOnDrop, String) {
    let mut command = Command::new(bin());
    command
        .args(["abb", "serve", "--rapid", "127.0.0.1:0"])
        .args(["--time-scale", "100"])
        .args(["--egm-to", &format!("127.0.0.1:{egm_port}")])
        .stderr(Stdio::null());
    let (server, ready) = spawn_ready(command, "abb serve");
    (server, ready["rapid"].as_str().unwrap().to_string())
}

fn follow_status(d: &Path, robot: &str, out: &str) -> serde_json::Value {
    ok(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--max-taps",
            "400",
            "--robot",
            robot,
            "--out",
            out,
        ],
    );
    json(&d.join(out))
}

#[test]
fn egm_follow_after_rapid_follow_on_one_controller_closes_its_contour() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let egm_port = free_udp_port();
    let (_server, rapid) = serve(egm_port);
    let first = follow_status(d, &format!("rapid://{rapid}"), "rapid.json");
    assert_eq!(first["status"], "closed", "{}", first["reason"]);
    let second = follow_status(d, &format!("egm://127.0.0.1:{egm_port}"), "egm.json");
    assert_eq!(second["status"], "closed", "{}", second["reason"]);
    assert!(second["egm"]["counters"]["answered"].as_u64().unwrap() > 0);
}

#[test]
fn collect_with_every_shipped_abb_setup_completes_a_bounded_run_over_rapid_and_egm() {
    let mut ran = 0;
    for entry in std::fs::read_dir(fixtures()).unwrap() {
        let path = entry.unwrap().path();
        if !path.to_string_lossy().ends_with("-abb.toml") {
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let egm_port = free_udp_port();
        let (_server, rapid) = serve(egm_port);
        let setup = path.to_str().unwrap();
        // The real sensor's stand-in: the simulated TacTip tapping where the controller says.
        for (robot, out) in [
            (format!("rapid://{rapid}"), "over-rapid"),
            (format!("egm://127.0.0.1:{egm_port}"), "over-egm"),
        ] {
            let output = ok(
                d,
                &[
                    "collect",
                    "--setup",
                    setup,
                    "--robot",
                    &robot,
                    "--sensor",
                    "tactip-edge",
                    "--max-taps",
                    "3",
                    "--out",
                    out,
                ],
            );
            let summary: serde_json::Value =
                serde_json::from_slice(output.stdout.trim_ascii()).unwrap();
            assert_eq!(summary["paused"], true, "{summary}");
            assert_eq!(summary["taps_done"], 3, "{summary}");
        }
        ran += 1;
    }
    assert!(ran >= 1, "no shipped *-abb.toml setups");
}

/// The shipped roller setup drives `manipulate` in simulation and, with `--robot`, on one
/// `abb serve` controller over RAPID and then over EGM: the arm follows the trajectory and
/// the cylinder simulated under the poses it reports rolls with it, so every run tracks the
/// paper's trajectory. Options that cannot apply to a controller are refused by name.
#[test]
fn the_roller_setup_drives_manipulate_in_simulation_and_over_rapid_and_egm() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let setup = fixtures().join("tactip-roller-sim.toml");
    let setup = setup.to_str().unwrap();
    let egm_port = free_udp_port();
    let (_server, rapid) = serve(egm_port);
    let rapid_url = format!("rapid://{rapid}");
    for (robot, out) in [
        ("sim".to_string(), "sim.json"),
        (rapid_url.clone(), "rapid.json"),
        (format!("egm://127.0.0.1:{egm_port}"), "egm.json"),
    ] {
        ok(
            d,
            &[
                "manipulate",
                "--setup",
                setup,
                "--robot",
                &robot,
                "--duration-s",
                "12",
                "--out",
                out,
            ],
        );
        let log = json(&d.join(out));
        let what = format!("{robot}: {}", log["summary"]);
        assert_eq!(log["status"], "finished", "{what}");
        // one tap a second, at t = 0 and at the end
        assert_eq!(log["steps"].as_array().unwrap().len(), 13, "{what}");
        // every step knows where the cylinder really is, and the loop keeps it on the
        // trajectory (the paper's online runs: a few mm)
        assert!(log["steps"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["true_mm"].is_number()));
        let tracking = log["summary"]["mean_tracking_error_mm"].as_f64().unwrap();
        assert!(tracking < 3.0, "{what}");
    }
    fails(
        d,
        &[
            "manipulate",
            "--robot",
            &rapid_url,
            "--replay",
            "--out",
            "x.json",
        ],
        "--replay replays the simulated test set",
    );
    fails(
        d,
        &[
            "manipulate",
            "--robot",
            &rapid_url,
            "--robot-noise-mm",
            "0.2",
            "--out",
            "x.json",
        ],
        "--robot-noise-mm is the simulated robot's placement noise",
    );
}

#[test]
fn one_setup_drives_follow_collect_and_manipulate_in_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("rig.toml"),
        format!("{SIM_SETUP}\n[collect]\nmax_taps = 4\n"),
    )
    .unwrap();
    ok(d, &["follow", "--setup", "rig.toml", "--out", "f.json"]);
    assert_eq!(json(&d.join("f.json"))["status"], "closed");
    let out = ok(d, &["collect", "--setup", "rig.toml", "--out", "c"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"taps_done\":4"));
    // Without [robot.safety] the default envelope (floor at 40 mm) refuses the first press, and
    // the message says which limit and where to change it; exit 4.
    let start = SIM_SETUP.find("[robot.safety]").unwrap();
    let end = SIM_SETUP.find("[sensor]").unwrap();
    let tight = format!("{}{}", &SIM_SETUP[..start], &SIM_SETUP[end..]);
    std::fs::write(d.join("tight.toml"), tight).unwrap();
    let out = fails(
        d,
        &["collect", "--setup", "tight.toml", "--out", "t"],
        "below the floor z = 40 mm",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("to change the limit: robot.safety"), "{err}");
    assert_eq!(out.status.code(), Some(4));
    let roller = fixtures().join("tactip-roller-sim.toml");
    ok(
        d,
        &[
            "manipulate",
            "--setup",
            roller.to_str().unwrap(),
            "--duration-s",
            "5",
            "--out",
            "m.json",
        ],
    );
    let m = json(&d.join("m.json"));
    assert_eq!(m["alpha"], 0.95);
    assert_eq!(m["seed"], 1);
    assert_eq!(m["disturbance"]["applied"], false);
}

#[test]
fn follow_takes_the_infogain_policy_by_name_and_closes_a_disk() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--sensor",
            "icub-edge",
            "--policy",
            "infogain",
            "--seed",
            "1",
            "--out",
            "run.json",
        ],
    );
    let run = json(&d.join("run.json"));
    assert_eq!(run["status"], "closed", "{}", run["reason"]);
    fails(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--policy",
            "wander",
            "--out",
            "x.json",
        ],
        "edge-servo, fixation, infogain",
    );
}
