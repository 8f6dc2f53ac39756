//! EgmRobot datagrams (controller → sensor): decoding, pose conversion and the session rules
//! must never panic, whatever the bytes.

use activetouch_abb::egm::{decode_robot, pose_from_egm, Readiness, SessionTracker};

pub fn run(data: &[u8]) {
    let mut session = SessionTracker::new(3, 10, 200);
    // Feed the input as a stream of datagrams split at 0xFF 0xFF markers, so the session
    // tracker sees sequences too.
    for chunk in data.split(|b| *b == 0xFF) {
        if let Ok(msg) = decode_robot(chunk) {
            let _ = Readiness::of(&msg).describe();
            if let Some(header) = msg.header.as_ref() {
                let _ = session.observe(header);
            }
            if let Some(p) = msg.feed_back.as_ref().and_then(|f| f.cartesian.as_ref()) {
                if let Some(pose) = pose_from_egm(p) {
                    assert!(pose.is_finite());
                }
            }
        }
    }
}
