//! SocketCAN round trip on `vcan0` (feature `socketcan`). Runs where `vcan0` exists or can be
//! created (root and the `vcan` kernel module); otherwise prints why it is skipped.
#![cfg(feature = "socketcan")]

use activetouch_devices::{Pose, TactileSensor, TapContext};
use activetouch_hal::icub::{
    encode, CanTransport, FingertipConfig, IcubFingertip, SkinId, SocketCanTransport,
};
use std::process::Command;

fn vcan0_available() -> Result<(), String> {
    if std::path::Path::new("/sys/class/net/vcan0").exists() {
        return Ok(());
    }
    let run = |args: &[&str]| {
        Command::new(args[0])
            .args(&args[1..])
            .output()
            .map_err(|e| format!("cannot run `{}`: {e}", args.join(" ")))
            .and_then(|o| {
                if o.status.success() {
                    Ok(())
                } else {
                    Err(format!(
                        "`{}` failed: {}",
                        args.join(" "),
                        String::from_utf8_lossy(&o.stderr).trim()
                    ))
                }
            })
    };
    let _ = run(&["modprobe", "vcan"]);
    run(&["ip", "link", "add", "dev", "vcan0", "type", "vcan"])?;
    run(&["ip", "link", "set", "up", "vcan0"])
}

#[test]
fn fingertip_frames_roundtrip_over_vcan0() {
    if let Err(why) = vcan0_available() {
        eprintln!("SKIPPED: no vcan0 and it cannot be created here ({why})");
        return;
    }
    let mut tx = SocketCanTransport::open("vcan0").expect("open vcan0 for sending");
    let rx = SocketCanTransport::open("vcan0").expect("open vcan0 for receiving");
    let mut tip = IcubFingertip::new(rx, FingertipConfig::default()).unwrap();
    let id = SkinId {
        class: 4,
        board: 14,
        triangle: 0,
    };
    let mut raw = [245u8; 12];
    raw[5] = 200;
    for frame in encode(id, &raw, None)
        .iter()
        .chain(encode(id, &raw, None).iter())
    {
        tx.send(frame).unwrap();
    }
    let tap = tip
        .record_tap(&TapContext {
            pose: Pose::identity(),
            n_samples: 2,
        })
        .unwrap();
    assert_eq!(tap.sample(1)[5], 55.0);
    assert_eq!(tap.sample(1)[0], 10.0);
}
