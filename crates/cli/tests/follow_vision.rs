//! `activetouch follow --vision sim|depth.png --sigma s` (exploration paper §III-B): every
//! decision episode starts from the eq. 9 visual prior; bad camera input is an error, and a
//! frame in which vision finds nothing makes the follower go on by touch alone with a warning.

use std::path::Path;
use std::process::{Command, Output};

fn activetouch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> Output {
    let out = activetouch(args);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A budget-limited run that completed: closed (exit 0) or its budget spent (exit 3, the log
/// written all the same).
fn ran(args: &[&str]) -> Output {
    let out = activetouch(args);
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn fails(args: &[&str], needles: &[&str]) {
    let out = activetouch(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should have failed");
    for n in needles {
        assert!(
            err.contains(n),
            "{args:?}: error {err:?} should mention {n:?}"
        );
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A short `follow` around the 50 mm disk of the exploration paper (the camera frames it).
fn follow<'a>(out: &'a Path, extra: &[&'a str], max_taps: &'a str) -> Vec<&'a str> {
    let mut args = vec![
        "follow",
        "--object",
        "disk:radius=50",
        "--seed",
        "3",
        "--max-taps",
        max_taps,
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    args
}

#[test]
fn vision_sim_starts_every_episode_from_the_visual_prior_and_closes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.json");
    let o = ran(&follow(
        &out,
        &["--vision", "sim", "--sigma", "0.3"],
        "2000",
    ));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("vision: visual prior σ = 0.3"), "{stdout}");
    let run = json(&out);
    let v = &run["vision"];
    assert_eq!(v["used"], true, "{v}");
    assert_eq!(v["source"], "sim");
    assert_eq!(v["sigma"], 0.3);
    assert!(v["warning"].is_null());
    // The visual contour of the 50 mm disk lies inside it (paper Fig. 9A).
    let contour = v["contour_mm"].as_array().unwrap();
    assert!(contour.len() > 20, "{} contour points", contour.len());
    let mean_r = contour
        .iter()
        .map(|p| p[0].as_f64().unwrap().hypot(p[1].as_f64().unwrap()))
        .sum::<f64>()
        / contour.len() as f64;
    assert!(mean_r > 35.0 && mean_r < 50.0, "mean radius {mean_r}");
    let n_decisions = run["summary"]["n_decisions"].as_u64().unwrap();
    let with_prior = v["episodes_with_visual_prior"].as_u64().unwrap();
    // The first episode and one after each decision but the closing one (and each backtrack).
    assert!(with_prior >= n_decisions, "{with_prior} vs {n_decisions}");
    assert_eq!(v["episodes_with_uniform_prior"], 0);
    assert_eq!(run["status"], "closed", "{}", run["reason"]);
}

/// The paper's recommended σ = 0.3 traces the 50 mm disk closer than touch alone (Table I: 2.1
/// against 3.4 mm radial error): the simulated TacTip presses deeper on the disk than on its
/// training edge and settles outside it, and the visual contour, inside the disk, pulls it back.
#[test]
fn the_papers_sigma_traces_the_disk_closer_than_touch_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (touch, fused) = (dir.path().join("touch.json"), dir.path().join("fused.json"));
    ran(&follow(&touch, &[], "2000"));
    ran(&follow(
        &fused,
        &["--vision", "sim", "--sigma", "0.3"],
        "2000",
    ));
    let (touch, fused) = (json(&touch), json(&fused));
    assert_eq!(touch["status"], "closed", "{}", touch["reason"]);
    assert_eq!(fused["status"], "closed", "{}", fused["reason"]);
    let error = |run: &serde_json::Value| {
        run["summary"]["mean_position_error_mm"]
            .as_f64()
            .expect("a closed run has a position error")
    };
    assert!(
        error(&fused) < 0.75 * error(&touch),
        "σ = 0.3: {:.2} mm, touch alone: {:.2} mm",
        error(&fused),
        error(&touch)
    );
}

#[test]
fn vision_from_a_depth_png_with_its_extrinsics_matches_the_simulated_camera() {
    let dir = tempfile::tempdir().unwrap();
    let (png, cam) = (dir.path().join("d.png"), dir.path().join("cam.toml"));
    ok(&[
        "vision",
        "render",
        "--object",
        "disk:radius=50",
        "--thickness-mm",
        "20",
        "--seed",
        "3",
        "--write-extrinsics",
        s(&cam),
        "--out",
        s(&png),
    ]);
    let out = dir.path().join("run.json");
    ran(&follow(
        &out,
        &[
            "--vision",
            s(&png),
            "--intrinsics",
            "kinect2",
            "--extrinsics",
            s(&cam),
            "--sigma",
            "1",
        ],
        "40",
    ));
    let v = json(&out)["vision"].clone();
    assert_eq!(v["used"], true, "{v}");
    assert_eq!(v["sigma"], 1.0);
    assert!(v["episodes_with_visual_prior"].as_u64().unwrap() >= 1);
    let centroid = &v["pipeline"]["contour_centroid_mm"];
    assert!(
        centroid[0].as_f64().unwrap().abs() < 5.0 && centroid[1].as_f64().unwrap().abs() < 10.0,
        "the contour is in the robot frame around the disk: {centroid}"
    );
    // Without the extrinsics the contour is in the camera frame, nowhere near the disk, but
    // the pipeline itself still runs.
    let plain = dir.path().join("plain.json");
    ran(&follow(&plain, &["--vision", s(&png)], "5"));
    assert_eq!(json(&plain)["vision"]["used"], true);
}

#[test]
fn vision_that_finds_nothing_falls_back_to_touch_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    // All invalid, and a fronto-parallel wall (one plane that reaches the image border: the
    // region never closes).
    for (name, depth, why) in [
        ("zero.png", 0u16, "no valid pixel"),
        ("wall.png", 1000u16, "does not close"),
    ] {
        let png = dir.path().join(name);
        activetouch_vision::io::write_depth_png_u16(&png, 512, 424, &vec![depth; 512 * 424])
            .unwrap();
        let out = dir.path().join(format!("{name}.json"));
        let o = ran(&follow(&out, &["--vision", s(&png)], "30"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("warning: vision gave no contour") && err.contains(why),
            "{name}: {err}"
        );
        let run = json(&out);
        let v = &run["vision"];
        assert_eq!(v["used"], false, "{v}");
        assert!(v["warning"].as_str().unwrap().contains(why));
        assert!(v["contour_mm"].is_null());
        assert_eq!(v["episodes_with_visual_prior"], 0);
        assert!(
            run["summary"]["n_taps"].as_u64().unwrap() > 0,
            "touch went on"
        );
    }
}

#[test]
fn bad_camera_input_is_an_error_that_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("run.json");
    let small = d.join("small.png");
    activetouch_vision::io::write_depth_png_u16(&small, 64, 48, &vec![900; 64 * 48]).unwrap();
    fails(
        &follow(&out, &["--vision", s(&small)], "5"),
        &["64x48", "512x424", "--intrinsics"],
    );
    // Intrinsics that do not match the frame.
    let k = d.join("k.toml");
    std::fs::write(
        &k,
        "width = 640\nheight = 480\nfx = 500.0\nfy = 500.0\ncx = 320.0\ncy = 240.0\n",
    )
    .unwrap();
    let frame = d.join("frame.png");
    activetouch_vision::io::write_depth_png_u16(&frame, 512, 424, &vec![900; 512 * 424]).unwrap();
    fails(
        &follow(&out, &["--vision", s(&frame), "--intrinsics", s(&k)], "5"),
        &["512x424", "640x480"],
    );
    // Not a PNG, a missing file, bad extrinsics.
    let text = d.join("notes.png");
    std::fs::write(&text, "not a png").unwrap();
    fails(&follow(&out, &["--vision", s(&text)], "5"), &["notes.png"]);
    fails(
        &follow(&out, &["--vision", s(&d.join("missing.png"))], "5"),
        &["missing.png", "sim"],
    );
    let cam = d.join("cam.toml");
    std::fs::write(&cam, "translation_mm = [0, 0]\n").unwrap();
    fails(
        &follow(&out, &["--vision", s(&frame), "--extrinsics", s(&cam)], "5"),
        &["cam.toml"],
    );
    // σ must be positive and needs --vision; the simulated camera has its own calibration.
    fails(
        &follow(&out, &["--vision", "sim", "--sigma", "0"], "5"),
        &["--sigma"],
    );
    fails(&follow(&out, &["--sigma", "0.3"], "5"), &["--vision"]);
    fails(
        &follow(&out, &["--vision", "sim", "--intrinsics", s(&k)], "5"),
        &["--vision sim"],
    );
    // A live camera in a build without its feature, an unknown camera, and intrinsics given
    // for a camera that reports its own.
    #[cfg(not(feature = "kinect2"))]
    fails(
        &follow(&out, &["--vision", "kinect2"], "5"),
        &["--vision kinect2", "--features kinect2"],
    );
    fails(
        &follow(
            &out,
            &["--vision", "kinect2:ABC", "--intrinsics", s(&k)],
            "5",
        ),
        &["--intrinsics", "camera's own"],
    );
    fails(
        &follow(&out, &["--vision", "kinect3"], "5"),
        &["kinect3", "kinect2[:SERIAL]"],
    );
    // a recording whose (relative) name starts like the camera's is still a recording
    std::fs::copy(&frame, d.join("kinect2_frame.png")).unwrap();
    let named = Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(d)
        .args(follow(
            Path::new("named.json"),
            &["--vision", "kinect2_frame.png"],
            "3",
        ))
        .output()
        .unwrap();
    // (three taps spend the budget: exit 3, the run completed)
    assert_eq!(
        named.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&named.stderr)
    );
    assert!(!out.exists(), "no run log is written for refused input");
}

/// `vision capture --camera sim` takes its frame through the same camera interface a Kinect V2
/// has: the frame is the one `vision render` gives for the same scene, and the intrinsics it
/// writes read back as the camera's.
#[test]
fn vision_capture_writes_the_camera_frame_and_its_intrinsics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (captured, rendered, k) = (d.join("c.png"), d.join("r.png"), d.join("k.toml"));
    let object = "disk:radius=40";
    ok(&[
        "vision",
        "capture",
        "--camera",
        "sim",
        "--object",
        object,
        "--write-intrinsics",
        s(&k),
        "--out",
        s(&captured),
    ]);
    ok(&[
        "vision",
        "render",
        "--object",
        object,
        "--out",
        s(&rendered),
    ]);
    let (a, b) = (
        activetouch_vision::io::read_depth_png(&captured).unwrap(),
        activetouch_vision::io::read_depth_png(&rendered).unwrap(),
    );
    assert_eq!((a.width(), a.height()), (512, 424));
    assert_eq!(a.to_u16_mm(), b.to_u16_mm());
    assert!(a.to_u16_mm().iter().any(|&z| z > 0));
    let text = std::fs::read_to_string(&k).unwrap();
    let intrinsics: activetouch_vision::Intrinsics = toml::from_str(&text).unwrap();
    assert_eq!(intrinsics, activetouch_vision::Intrinsics::kinect2());
    // `--skip` drops frames of the stream: the noise differs from the first frame's.
    let later = d.join("later.png");
    ok(&[
        "vision",
        "capture",
        "--camera",
        "sim",
        "--object",
        object,
        "--skip",
        "2",
        "--out",
        s(&later),
    ]);
    let c = activetouch_vision::io::read_depth_png(&later).unwrap();
    assert_ne!(c.to_u16_mm(), a.to_u16_mm());
    #[cfg(not(feature = "kinect2"))]
    fails(
        &[
            "vision",
            "capture",
            "--camera",
            "kinect2",
            "--out",
            s(&d.join("x.png")),
        ],
        &["--features kinect2", "docs/hardware.md"],
    );
    fails(
        &[
            "vision",
            "capture",
            "--camera",
            "webcam",
            "--out",
            s(&d.join("x.png")),
        ],
        &["webcam", "kinect2:SERIAL", "sim"],
    );
    assert!(!d.join("x.png").exists());
}

/// With the `kinect2` feature, against the stand-in libfreenect2 `.ci/run` builds
/// (`crates/hal/tests/fake_freenect2`): the frame and the intrinsics are the device's own, and
/// `follow --vision kinect2` runs on its live frame.
#[cfg(feature = "kinect2")]
#[test]
fn vision_from_a_live_kinect2_uses_the_devices_own_intrinsics() {
    if std::env::var("ACTIVETOUCH_FAKE_FREENECT2").as_deref() != Ok("1") {
        eprintln!("skipped: needs the stand-in libfreenect2 (ACTIVETOUCH_FAKE_FREENECT2=1)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (png, k) = (d.join("live.png"), d.join("k.toml"));
    ok(&[
        "vision",
        "capture",
        "--camera",
        "kinect2:FAKE0001",
        "--skip",
        "2",
        "--write-intrinsics",
        s(&k),
        "--out",
        s(&png),
    ]);
    let frame = activetouch_vision::io::read_depth_png(&png)
        .unwrap()
        .to_u16_mm();
    assert_eq!(&frame[..4], &[0, 0, 0, 3], "the third frame of the stream");
    let intrinsics: activetouch_vision::Intrinsics =
        toml::from_str(&std::fs::read_to_string(&k).unwrap()).unwrap();
    assert_eq!(
        (intrinsics.fx, intrinsics.cx, intrinsics.cy),
        (366.25, 256.5, 207.0)
    );
    let out = d.join("run.json");
    ran(&follow(&out, &["--vision", "kinect2"], "5"));
    assert!(json(&out)["vision"].is_object());
}
