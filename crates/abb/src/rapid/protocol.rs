//! The bytes of the RAPID socket server protocol (the "cri / open_abb" server), shared by the
//! client ([`super::RapidClient`]), the virtual controller's server and the fuzz targets.
//!
//! Every request is a big-endian `u16` command code followed by big-endian IEEE-754 `f32`
//! arguments (and one `u16` flag for set zone). Every reply starts with a `u16` ack (1 = OK,
//! 0 = ERROR); get joints and get pose append 6 or 7 `f32`, get info appends ASCII text up to the
//! end of the datagram, close has no reply at all.

use std::fmt;

/// Command codes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RapidCommand {
    GetInfo,
    MoveJoints,
    MoveLinear,
    MoveCircular,
    SetTool,
    SetWorkObject,
    SetSpeed,
    SetZone,
    GetJoints,
    GetPose,
    Close,
}

impl RapidCommand {
    pub const ALL: [RapidCommand; 11] = [
        RapidCommand::GetInfo,
        RapidCommand::MoveJoints,
        RapidCommand::MoveLinear,
        RapidCommand::MoveCircular,
        RapidCommand::SetTool,
        RapidCommand::SetWorkObject,
        RapidCommand::SetSpeed,
        RapidCommand::SetZone,
        RapidCommand::GetJoints,
        RapidCommand::GetPose,
        RapidCommand::Close,
    ];

    /// The `u16` code that starts the request.
    pub fn code(self) -> u16 {
        match self {
            RapidCommand::GetInfo => 0,
            RapidCommand::MoveJoints => 1,
            RapidCommand::MoveLinear => 2,
            RapidCommand::MoveCircular => 3,
            RapidCommand::SetTool => 4,
            RapidCommand::SetWorkObject => 5,
            RapidCommand::SetSpeed => 6,
            RapidCommand::SetZone => 7,
            RapidCommand::GetJoints => 8,
            RapidCommand::GetPose => 9,
            RapidCommand::Close => 99,
        }
    }

    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.code() == code)
    }

    /// Total request length in bytes, code included.
    pub fn request_len(self) -> usize {
        match self {
            RapidCommand::GetInfo
            | RapidCommand::GetJoints
            | RapidCommand::GetPose
            | RapidCommand::Close => 2,
            RapidCommand::MoveJoints => 26,
            RapidCommand::MoveLinear | RapidCommand::SetTool | RapidCommand::SetWorkObject => 30,
            RapidCommand::MoveCircular => 58,
            RapidCommand::SetSpeed => 10,
            RapidCommand::SetZone => 16,
        }
    }

    /// Length of a successful (ack 1) reply, ack included.
    pub fn reply_len(self) -> ReplyLen {
        match self {
            RapidCommand::GetInfo => ReplyLen::AckThenText,
            RapidCommand::GetJoints => ReplyLen::Exact(26),
            RapidCommand::GetPose => ReplyLen::Exact(30),
            RapidCommand::Close => ReplyLen::None,
            _ => ReplyLen::Exact(2),
        }
    }

    /// The name used in error messages (and in the CLI's `--ack0-on`).
    pub fn name(self) -> &'static str {
        match self {
            RapidCommand::GetInfo => "get_info",
            RapidCommand::MoveJoints => "move_joints",
            RapidCommand::MoveLinear => "move_linear",
            RapidCommand::MoveCircular => "move_circular",
            RapidCommand::SetTool => "set_tool",
            RapidCommand::SetWorkObject => "set_work_object",
            RapidCommand::SetSpeed => "set_speed",
            RapidCommand::SetZone => "set_zone",
            RapidCommand::GetJoints => "get_joints",
            RapidCommand::GetPose => "get_pose",
            RapidCommand::Close => "close",
        }
    }

    /// Parses a name as printed by [`RapidCommand::name`] (also accepts the numeric code).
    pub fn from_name(name: &str) -> Option<Self> {
        let name = name.trim();
        if let Ok(code) = name.parse::<u16>() {
            return Self::from_code(code);
        }
        let normal = name.replace('-', "_").to_ascii_lowercase();
        Self::ALL.into_iter().find(|c| c.name() == normal)
    }

    /// Commands that move the robot.
    pub fn is_motion(self) -> bool {
        matches!(
            self,
            RapidCommand::MoveJoints | RapidCommand::MoveLinear | RapidCommand::MoveCircular
        )
    }
}

impl fmt::Display for RapidCommand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (code {})", self.name(), self.code())
    }
}

/// How many bytes a successful reply has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyLen {
    /// Exactly this many bytes, ack included.
    Exact(usize),
    /// A 2-byte ack, then ASCII text to the end of the server's single send.
    AckThenText,
    /// No reply at all (close).
    None,
}

/// A pose on the wire: `x, y, z` (mm), `qw, qx, qy, qz`.
pub type WirePose = [f32; 7];

/// One request, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RapidRequest {
    GetInfo,
    MoveJoints {
        joints_deg: [f32; 6],
    },
    MoveLinear {
        pose: WirePose,
    },
    MoveCircular {
        via: WirePose,
        end: WirePose,
    },
    SetTool {
        tool: WirePose,
    },
    SetWorkObject {
        work_object: WirePose,
    },
    SetSpeed {
        linear_mm_s: f32,
        angular_deg_s: f32,
    },
    SetZone {
        fine: bool,
        pzone_tcp_mm: f32,
        pzone_ori_mm: f32,
        zone_ori_deg: f32,
    },
    GetJoints,
    GetPose,
    Close,
    /// A code the server does not know; it answers ack 0.
    Unknown {
        code: u16,
    },
}

/// Why request bytes could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestDecodeError {
    #[error("empty request: need at least the 2-byte command code, got {got} byte(s)")]
    NoCode { got: usize },
    #[error("request `{command}` is truncated: needs {needed} bytes, got {got}")]
    Truncated {
        command: RapidCommand,
        needed: usize,
        got: usize,
    },
}

/// Why reply bytes could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyDecodeError {
    #[error("reply to `{command}` is truncated: needs {needed} bytes, got {got}")]
    Truncated {
        command: RapidCommand,
        needed: usize,
        got: usize,
    },
    #[error("reply to `{command}` has ack {ack}, which is neither 1 (OK) nor 0 (ERROR)")]
    BadAck { command: RapidCommand, ack: u16 },
    #[error("reply to `{command}` is ack 0 (the server refused or failed the command)")]
    AckZero { command: RapidCommand },
    #[error("reply to `{command}` has {extra} unexpected trailing byte(s)")]
    Trailing { command: RapidCommand, extra: usize },
    #[error("reply to `{command}` contains a non-finite number")]
    NonFinite { command: RapidCommand },
    #[error("`{command}` has no reply")]
    NoReply { command: RapidCommand },
}

/// A decoded successful reply.
#[derive(Debug, Clone, PartialEq)]
pub enum RapidReply {
    Ack,
    Info(String),
    Joints([f32; 6]),
    Pose(WirePose),
}

fn put_f32s(out: &mut Vec<u8>, values: &[f32]) {
    for v in values {
        out.extend_from_slice(&v.to_be_bytes());
    }
}

fn get_f32s<const N: usize>(bytes: &[u8]) -> [f32; N] {
    let mut out = [0.0f32; N];
    for (i, chunk) in bytes.chunks_exact(4).take(N).enumerate() {
        out[i] = f32::from_be_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
    }
    out
}

impl RapidRequest {
    pub fn command(&self) -> Option<RapidCommand> {
        Some(match self {
            RapidRequest::GetInfo => RapidCommand::GetInfo,
            RapidRequest::MoveJoints { .. } => RapidCommand::MoveJoints,
            RapidRequest::MoveLinear { .. } => RapidCommand::MoveLinear,
            RapidRequest::MoveCircular { .. } => RapidCommand::MoveCircular,
            RapidRequest::SetTool { .. } => RapidCommand::SetTool,
            RapidRequest::SetWorkObject { .. } => RapidCommand::SetWorkObject,
            RapidRequest::SetSpeed { .. } => RapidCommand::SetSpeed,
            RapidRequest::SetZone { .. } => RapidCommand::SetZone,
            RapidRequest::GetJoints => RapidCommand::GetJoints,
            RapidRequest::GetPose => RapidCommand::GetPose,
            RapidRequest::Close => RapidCommand::Close,
            RapidRequest::Unknown { .. } => return None,
        })
    }

    /// The request bytes, exactly as one client `send`.
    pub fn encode(&self) -> Vec<u8> {
        let code = match self {
            RapidRequest::Unknown { code } => *code,
            known => known.command().map_or(u16::MAX, RapidCommand::code),
        };
        let mut out = Vec::with_capacity(58);
        out.extend_from_slice(&code.to_be_bytes());
        match self {
            RapidRequest::MoveJoints { joints_deg } => put_f32s(&mut out, joints_deg),
            RapidRequest::MoveLinear { pose: p }
            | RapidRequest::SetTool { tool: p }
            | RapidRequest::SetWorkObject { work_object: p } => put_f32s(&mut out, p),
            RapidRequest::MoveCircular { via, end } => {
                put_f32s(&mut out, via);
                put_f32s(&mut out, end);
            }
            RapidRequest::SetSpeed {
                linear_mm_s,
                angular_deg_s,
            } => put_f32s(&mut out, &[*linear_mm_s, *angular_deg_s]),
            RapidRequest::SetZone {
                fine,
                pzone_tcp_mm,
                pzone_ori_mm,
                zone_ori_deg,
            } => {
                out.extend_from_slice(&u16::from(*fine).to_be_bytes());
                put_f32s(&mut out, &[*pzone_tcp_mm, *pzone_ori_mm, *zone_ori_deg]);
            }
            _ => {}
        }
        out
    }

    /// Decodes one request the way the server does: dispatch on the first two bytes, read the
    /// arguments that command needs, ignore anything after them.
    pub fn decode(bytes: &[u8]) -> Result<Self, RequestDecodeError> {
        if bytes.len() < 2 {
            return Err(RequestDecodeError::NoCode { got: bytes.len() });
        }
        let code = u16::from_be_bytes([bytes[0], bytes[1]]);
        let Some(command) = RapidCommand::from_code(code) else {
            return Ok(RapidRequest::Unknown { code });
        };
        let needed = command.request_len();
        if bytes.len() < needed {
            return Err(RequestDecodeError::Truncated {
                command,
                needed,
                got: bytes.len(),
            });
        }
        let args = &bytes[2..needed];
        Ok(match command {
            RapidCommand::GetInfo => RapidRequest::GetInfo,
            RapidCommand::MoveJoints => RapidRequest::MoveJoints {
                joints_deg: get_f32s(args),
            },
            RapidCommand::MoveLinear => RapidRequest::MoveLinear {
                pose: get_f32s(args),
            },
            RapidCommand::MoveCircular => RapidRequest::MoveCircular {
                via: get_f32s(&args[..28]),
                end: get_f32s(&args[28..]),
            },
            RapidCommand::SetTool => RapidRequest::SetTool {
                tool: get_f32s(args),
            },
            RapidCommand::SetWorkObject => RapidRequest::SetWorkObject {
                work_object: get_f32s(args),
            },
            RapidCommand::SetSpeed => {
                let [linear_mm_s, angular_deg_s] = get_f32s(args);
                RapidRequest::SetSpeed {
                    linear_mm_s,
                    angular_deg_s,
                }
            }
            RapidCommand::SetZone => {
                let fine = u16::from_be_bytes([args[0], args[1]]) != 0;
                let [pzone_tcp_mm, pzone_ori_mm, zone_ori_deg] = get_f32s(&args[2..]);
                RapidRequest::SetZone {
                    fine,
                    pzone_tcp_mm,
                    pzone_ori_mm,
                    zone_ori_deg,
                }
            }
            RapidCommand::GetJoints => RapidRequest::GetJoints,
            RapidCommand::GetPose => RapidRequest::GetPose,
            RapidCommand::Close => RapidRequest::Close,
        })
    }
}

/// The 2-byte ack the server sends.
pub fn encode_ack(ok: bool) -> [u8; 2] {
    u16::from(ok).to_be_bytes()
}

/// Encodes a successful reply as the server sends it.
pub fn encode_reply(reply: &RapidReply) -> Vec<u8> {
    let mut out = encode_ack(true).to_vec();
    match reply {
        RapidReply::Ack => {}
        RapidReply::Info(text) => out.extend_from_slice(text.as_bytes()),
        RapidReply::Joints(j) => put_f32s(&mut out, j),
        RapidReply::Pose(p) => put_f32s(&mut out, p),
    }
    out
}

/// Decodes the ack only (the first two bytes of any reply).
pub fn decode_ack(command: RapidCommand, bytes: &[u8]) -> Result<(), ReplyDecodeError> {
    if bytes.len() < 2 {
        return Err(ReplyDecodeError::Truncated {
            command,
            needed: 2,
            got: bytes.len(),
        });
    }
    match u16::from_be_bytes([bytes[0], bytes[1]]) {
        1 => Ok(()),
        0 => Err(ReplyDecodeError::AckZero { command }),
        ack => Err(ReplyDecodeError::BadAck { command, ack }),
    }
}

/// Decodes a whole reply to `command`. Refuses truncated or over-long replies, bad acks and
/// non-finite numbers; get info text that is not ASCII/UTF-8 is replaced lossily.
pub fn decode_reply(command: RapidCommand, bytes: &[u8]) -> Result<RapidReply, ReplyDecodeError> {
    decode_ack(command, bytes)?;
    let body = &bytes[2..];
    let check_len = |needed: usize| -> Result<(), ReplyDecodeError> {
        match bytes.len().cmp(&needed) {
            std::cmp::Ordering::Less => Err(ReplyDecodeError::Truncated {
                command,
                needed,
                got: bytes.len(),
            }),
            std::cmp::Ordering::Greater => Err(ReplyDecodeError::Trailing {
                command,
                extra: bytes.len() - needed,
            }),
            std::cmp::Ordering::Equal => Ok(()),
        }
    };
    match command.reply_len() {
        ReplyLen::None => Err(ReplyDecodeError::NoReply { command }),
        ReplyLen::AckThenText => Ok(RapidReply::Info(
            String::from_utf8_lossy(body).trim().to_string(),
        )),
        ReplyLen::Exact(n) => {
            check_len(n)?;
            match command {
                RapidCommand::GetJoints => {
                    let j: [f32; 6] = get_f32s(body);
                    if j.iter().any(|v| !v.is_finite()) {
                        return Err(ReplyDecodeError::NonFinite { command });
                    }
                    Ok(RapidReply::Joints(j))
                }
                RapidCommand::GetPose => {
                    let p: [f32; 7] = get_f32s(body);
                    if p.iter().any(|v| !v.is_finite()) {
                        return Err(ReplyDecodeError::NonFinite { command });
                    }
                    Ok(RapidReply::Pose(p))
                }
                _ => Ok(RapidReply::Ack),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_lengths_match_the_protocol_table() {
        let p = [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0];
        let cases = [
            (RapidRequest::GetInfo, 2),
            (
                RapidRequest::MoveJoints {
                    joints_deg: [0.0; 6],
                },
                26,
            ),
            (RapidRequest::MoveLinear { pose: p }, 30),
            (RapidRequest::MoveCircular { via: p, end: p }, 58),
            (RapidRequest::SetTool { tool: p }, 30),
            (RapidRequest::SetWorkObject { work_object: p }, 30),
            (
                RapidRequest::SetSpeed {
                    linear_mm_s: 20.0,
                    angular_deg_s: 20.0,
                },
                10,
            ),
            (
                RapidRequest::SetZone {
                    fine: true,
                    pzone_tcp_mm: 0.3,
                    pzone_ori_mm: 0.3,
                    zone_ori_deg: 0.03,
                },
                16,
            ),
            (RapidRequest::GetJoints, 2),
            (RapidRequest::GetPose, 2),
            (RapidRequest::Close, 2),
        ];
        for (request, len) in cases {
            let bytes = request.encode();
            assert_eq!(bytes.len(), len, "{request:?}");
            assert_eq!(bytes.len(), request.command().unwrap().request_len());
            assert_eq!(RapidRequest::decode(&bytes).unwrap(), request);
        }
    }

    #[test]
    fn move_linear_is_big_endian() {
        let bytes = RapidRequest::MoveLinear {
            pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        }
        .encode();
        assert_eq!(&bytes[..6], &[0x00, 0x02, 0x3f, 0x80, 0x00, 0x00]);
    }

    #[test]
    fn set_zone_layout_is_u16_flag_then_three_floats() {
        let bytes = RapidRequest::SetZone {
            fine: true,
            pzone_tcp_mm: 1.0,
            pzone_ori_mm: 1.0,
            zone_ori_deg: 0.1,
        }
        .encode();
        assert_eq!(&bytes[..4], &[0x00, 0x07, 0x00, 0x01]);
        assert_eq!(&bytes[4..8], &1.0f32.to_be_bytes());
    }

    #[test]
    fn unknown_and_truncated_requests() {
        assert_eq!(
            RapidRequest::decode(&[0, 42]).unwrap(),
            RapidRequest::Unknown { code: 42 }
        );
        assert!(matches!(
            RapidRequest::decode(&[0, 2, 0, 0]),
            Err(RequestDecodeError::Truncated { needed: 30, .. })
        ));
        assert!(matches!(
            RapidRequest::decode(&[1]),
            Err(RequestDecodeError::NoCode { got: 1 })
        ));
    }

    #[test]
    fn replies_decode_and_refuse_bad_bytes() {
        let pose = [400.0, 0.0, 200.0, 0.0, 0.0, 1.0, 0.0];
        let bytes = encode_reply(&RapidReply::Pose(pose));
        assert_eq!(bytes.len(), 30);
        assert_eq!(
            decode_reply(RapidCommand::GetPose, &bytes).unwrap(),
            RapidReply::Pose(pose)
        );
        assert!(matches!(
            decode_reply(RapidCommand::GetPose, &bytes[..29]),
            Err(ReplyDecodeError::Truncated { .. })
        ));
        assert!(matches!(
            decode_reply(RapidCommand::MoveLinear, &[0, 0]),
            Err(ReplyDecodeError::AckZero {
                command: RapidCommand::MoveLinear
            })
        ));
        assert!(matches!(
            decode_reply(RapidCommand::MoveLinear, &[0, 7]),
            Err(ReplyDecodeError::BadAck { ack: 7, .. })
        ));
        let mut nan = encode_reply(&RapidReply::Joints([0.0; 6]));
        nan[2..6].copy_from_slice(&f32::NAN.to_be_bytes());
        assert!(matches!(
            decode_reply(RapidCommand::GetJoints, &nan),
            Err(ReplyDecodeError::NonFinite { .. })
        ));
        let info = encode_reply(&RapidReply::Info("1-1, 6.08, IRB 120, 127.0.0.1".into()));
        assert_eq!(
            decode_reply(RapidCommand::GetInfo, &info).unwrap(),
            RapidReply::Info("1-1, 6.08, IRB 120, 127.0.0.1".into())
        );
    }

    #[test]
    fn command_names_round_trip() {
        for c in RapidCommand::ALL {
            assert_eq!(RapidCommand::from_name(c.name()), Some(c));
            assert_eq!(RapidCommand::from_code(c.code()), Some(c));
        }
        assert_eq!(
            RapidCommand::from_name("move-linear"),
            Some(RapidCommand::MoveLinear)
        );
        assert_eq!(RapidCommand::from_name("2"), Some(RapidCommand::MoveLinear));
    }
}
