//! The RAPID socket server protocol ("cri / open_abb" server): wire format and a blocking
//! client.

mod client;
mod protocol;

pub use client::{RapidClient, RapidClientConfig, RapidRobot, Zone};
pub use protocol::{
    decode_ack, decode_reply, encode_ack, encode_reply, RapidCommand, RapidReply, RapidRequest,
    ReplyDecodeError, ReplyLen, RequestDecodeError, WirePose,
};
