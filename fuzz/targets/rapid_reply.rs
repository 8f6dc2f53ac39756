//! RAPID server replies as the client decodes them: the first byte picks the command the reply
//! is read for, the rest is the reply.

use activetouch_abb::rapid::{decode_reply, RapidCommand, RapidReply};

pub fn run(data: &[u8]) {
    let Some((&pick, reply)) = data.split_first() else {
        return;
    };
    let command = RapidCommand::ALL[usize::from(pick) % RapidCommand::ALL.len()];
    match decode_reply(command, reply) {
        Ok(RapidReply::Pose(p)) => assert!(p.iter().all(|v| v.is_finite())),
        Ok(RapidReply::Joints(j)) => assert!(j.iter().all(|v| v.is_finite())),
        _ => {}
    }
}
