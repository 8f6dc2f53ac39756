//! The `kinect2` driver end to end — Rust, the C++ shim and the library it links — against the
//! stand-in libfreenect2 of `tests/fake_freenect2` (CI has no Kinect V2 and Debian has no
//! libfreenect2). Runs only where `.ci/run` built that stand-in and said so with
//! `ACTIVETOUCH_FAKE_FREENECT2=1`; elsewhere (a real libfreenect2, maybe a real device) it
//! prints why it skips.
#![cfg(feature = "kinect2")]

use activetouch_devices::{DepthCamera, DeviceError};
use activetouch_hal::kinect2::{Kinect2, HEIGHT, WIDTH};

fn fake_available() -> bool {
    if std::env::var("ACTIVETOUCH_FAKE_FREENECT2").as_deref() == Ok("1") {
        return true;
    }
    eprintln!(
        "skipped: these tests expect the stand-in libfreenect2 of tests/fake_freenect2 \
         (set ACTIVETOUCH_FAKE_FREENECT2=1 when FREENECT2_DIR points at it, as .ci/run does)"
    );
    false
}

#[test]
fn frames_and_intrinsics_come_from_the_device() {
    if !fake_available() {
        return;
    }
    let mut cam = Kinect2::open(None).unwrap();
    // the device's own factory intrinsics, not the generic Kinect V2 values
    let k = cam.intrinsics();
    assert_eq!((k.width, k.height), (WIDTH, HEIGHT));
    assert_eq!((k.fx, k.fy, k.cx, k.cy), (366.25, 366.25, 256.5, 207.0));
    let first = cam.capture().unwrap();
    assert_eq!((first.width, first.height), (WIDTH, HEIGHT));
    assert_eq!(first.depth_mm.len(), (WIDTH * HEIGHT) as usize);
    // NaN, negative and out-of-range depths are invalid (0); the rest are whole millimetres
    assert_eq!(&first.depth_mm[..4], &[0, 0, 0, 1]);
    let (w, h) = (WIDTH as usize, HEIGHT as usize);
    assert_eq!(first.depth_mm[(h / 2) * w + w / 2], 900);
    assert_eq!(first.depth_mm[10 * w + 10], 1000);
    assert_eq!(
        first.depth_mm.iter().filter(|&&z| z == 900).count(),
        100 * 100
    );
    assert_eq!(cam.last_ir()[w + 7], 1007);
    // each capture is the next frame of the stream
    let second = cam.capture().unwrap();
    assert_eq!(second.depth_mm[3], 2);
    // by serial number: the device's, or none
    assert!(Kinect2::open(Some("FAKE0001")).is_ok());
    match Kinect2::open(Some("NOSUCH")) {
        Err(DeviceError::Disconnected { device, reason }) => {
            assert!(
                device.contains("NOSUCH") && reason.contains("could not open"),
                "{reason}"
            );
        }
        other => panic!(
            "expected a refusal, got {:?}",
            other.map(|c| c.name().to_string())
        ),
    }
}

/// No device, and a device whose frames never come: errors that say so, no hang.
#[test]
fn a_missing_device_and_a_silent_stream_are_errors() {
    if !fake_available() {
        return;
    }
    // Both cases are set through the environment of a child process, so they do not leak
    // into the other test.
    if let Ok(case) = std::env::var("KINECT2_FAKE_CASE") {
        match case.as_str() {
            "none" => match Kinect2::open(None) {
                Err(DeviceError::Disconnected { reason, .. }) => {
                    assert!(reason.contains("no Kinect V2 found"), "{reason}")
                }
                other => panic!("expected no device, got {:?}", other.is_ok()),
            },
            "silent" => {
                let mut cam = Kinect2::open(None).unwrap();
                cam.set_timeout_ms(50);
                match cam.capture() {
                    Err(DeviceError::Timeout { command, .. }) => assert_eq!(command, "capture"),
                    other => panic!("expected a timeout, got {:?}", other.is_ok()),
                }
            }
            _ => unreachable!(),
        }
        return;
    }
    for (case, var, value) in [
        ("none", "FAKE_FREENECT2_DEVICES", "0"),
        ("silent", "FAKE_FREENECT2_TIMEOUT", "1"),
    ] {
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "a_missing_device_and_a_silent_stream_are_errors",
                "--exact",
                "--nocapture",
            ])
            .env("KINECT2_FAKE_CASE", case)
            .env(var, value)
            .status()
            .unwrap();
        assert!(status.success(), "case {case}");
    }
}
