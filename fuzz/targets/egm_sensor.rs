//! EgmSensor datagrams (sensor → controller), as the virtual controller decodes them.

use activetouch_abb::egm::{decode_sensor, pose_from_egm};

pub fn run(data: &[u8]) {
    if let Ok(msg) = decode_sensor(data) {
        if let Some(p) = msg.planned.as_ref().and_then(|p| p.cartesian.as_ref()) {
            if let Some(pose) = pose_from_egm(p) {
                assert!(pose.is_finite());
            }
        }
    }
}
