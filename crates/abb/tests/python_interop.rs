//! Runs `tests/interop/rapid_lab_client.py` — the RAPID protocol spoken with Python's `struct`
//! and sleep-then-recv, as the lab's existing client does — against the virtual controller.
//! Skipped (with a message) when `python3` is not installed.

use activetouch_abb::{VirtualController, VirtualControllerConfig};
use std::process::Command;

#[test]
fn lab_style_python_client_interoperates() {
    let python_ok = Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !python_ok {
        eprintln!("skipped lab_style_python_client_interoperates: python3 is not installed");
        return;
    }
    let vc = VirtualController::spawn(VirtualControllerConfig {
        rapid: Some("127.0.0.1:0".into()),
        time_scale: 20.0,
        ..Default::default()
    })
    .expect("virtual controller starts");
    let addr = vc.rapid_addr().unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/interop/rapid_lab_client.py"
    );
    let out = Command::new("python3")
        .arg(script)
        .arg(addr.ip().to_string())
        .arg(addr.port().to_string())
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "python interop failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("checks hold"), "{stdout}");
}
