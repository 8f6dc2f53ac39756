//! The CAN frame codec of the iCub skin / fingertip (see `shared/protocols/icub-skin-can.md`).
//!
//! One fingertip's 12 taxels travel in two 8-byte frames with the same 11-bit id
//! `class << 8 | board << 4 | triangle`: a head (byte 0 = 0x40, taxels 0..6 in bytes 1..7) and a
//! tail (byte 0 = 0xC0, taxels 7..11 in bytes 1..5, then diagnostics). Head and tail are told
//! apart by bit 7 of byte 0. Older firmware sends a 6-byte tail without diagnostics.

use serde::{Deserialize, Serialize};

/// Message class of periodic skin data.
pub const CLASS_PERIODIC_SKIN: u8 = 0x4;
/// Message class of periodic analog-sensor data (older skin setups).
pub const CLASS_PERIODIC_ANALOG_SENSOR: u8 = 0x3;
/// Message class of polling analog-sensor commands (board configuration).
pub const CLASS_POLLING_ANALOG_SENSOR: u8 = 0x2;
/// Command code of the skin board configuration message (`SET_BRD_CFG`).
pub const CMD_SET_BOARD_CONFIG: u8 = 0x4D;
/// Taxels of one fingertip.
pub const N_TAXELS: usize = 12;

/// A classic CAN 2.0 frame (up to 8 data bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    remote: bool,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A standard (11-bit id) data frame; `None` if the id or length is out of range.
    pub fn new(id: u32, data: &[u8]) -> Option<Self> {
        (id <= 0x7FF).then_some(())?;
        Self::build(id, false, data)
    }

    /// An extended (29-bit id) data frame.
    pub fn new_extended(id: u32, data: &[u8]) -> Option<Self> {
        (id <= 0x1FFF_FFFF).then_some(())?;
        Self::build(id, true, data)
    }

    /// A remote-transmission-request frame (no data, `dlc` requested bytes).
    pub fn new_remote(id: u32, extended: bool, dlc: u8) -> Option<Self> {
        let max = if extended { 0x1FFF_FFFF } else { 0x7FF };
        (id <= max && dlc <= 8).then_some(Self {
            id,
            extended,
            remote: true,
            len: dlc,
            data: [0; 8],
        })
    }

    fn build(id: u32, extended: bool, data: &[u8]) -> Option<Self> {
        if data.len() > 8 {
            return None;
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Some(Self {
            id,
            extended,
            remote: false,
            len: data.len() as u8,
            data: d,
        })
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn is_extended(&self) -> bool {
        self.extended
    }

    pub fn is_remote(&self) -> bool {
        self.remote
    }

    /// Data length code (bytes of payload).
    pub fn dlc(&self) -> usize {
        self.len as usize
    }

    pub fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            &self.data[..self.len as usize]
        }
    }
}

/// The parts of a skin frame id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct SkinId {
    /// Message class (bits 10..8): 4 = periodic skin, 3 = periodic analog sensor.
    pub class: u8,
    /// Sender board address (bits 7..4).
    pub board: u8,
    /// Triangle / fingertip number (bits 3..0).
    pub triangle: u8,
}

impl SkinId {
    pub fn from_can_id(id: u32) -> Option<Self> {
        (id <= 0x7FF).then_some(Self {
            class: ((id >> 8) & 0x7) as u8,
            board: ((id >> 4) & 0xF) as u8,
            triangle: (id & 0xF) as u8,
        })
    }

    /// The 11-bit id; fields are masked to their widths.
    pub fn can_id(&self) -> u32 {
        ((self.class as u32 & 0x7) << 8)
            | ((self.board as u32 & 0xF) << 4)
            | (self.triangle as u32 & 0xF)
    }

    /// Board and triangle, the identity of one fingertip regardless of class.
    pub fn source(&self) -> (u8, u8) {
        (self.board, self.triangle)
    }
}

/// Diagnostics carried by an 8-byte tail frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Taxels whose reading is out of the converter's range, bit `i` for taxel `i` (12 bits).
    pub out_of_range_mask: u16,
    /// Error flags (low nibble of byte 7): bit 0 no acknowledge, bit 1 not connected.
    pub error_flags: u8,
}

impl Diagnostics {
    pub fn no_ack(&self) -> bool {
        self.error_flags & 0x1 != 0
    }
    pub fn not_connected(&self) -> bool {
        self.error_flags & 0x2 != 0
    }
    pub fn is_ok(&self) -> bool {
        self.out_of_range_mask == 0 && self.error_flags == 0
    }
}

/// One decoded skin frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SkinFrame {
    /// Taxels 0..6.
    Head { id: SkinId, taxels: [u8; 7] },
    /// Taxels 7..11 and, with 8 bytes, diagnostics (`None` for a 6-byte tail).
    Tail {
        id: SkinId,
        taxels: [u8; 5],
        diagnostics: Option<Diagnostics>,
    },
}

impl SkinFrame {
    pub fn id(&self) -> SkinId {
        match self {
            SkinFrame::Head { id, .. } | SkinFrame::Tail { id, .. } => *id,
        }
    }
}

/// Why a CAN frame is not a skin frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SkinFrameError {
    #[error("CAN frame 0x{id:X}: extended ids are not skin frames")]
    ExtendedId { id: u32 },
    #[error("CAN frame 0x{id:03X}: remote frame carries no taxels")]
    Remote { id: u32 },
    #[error("CAN frame 0x{id:03X}: message class {class} is not skin data (expected 3 or 4)")]
    UnknownClass { id: u32, class: u8 },
    #[error("CAN frame 0x{id:03X}: {kind} frame with DLC {dlc} (expected {expected})")]
    WrongDlc {
        id: u32,
        kind: &'static str,
        dlc: usize,
        expected: &'static str,
    },
}

/// Decodes one frame. Never panics, whatever the bytes.
pub fn decode(frame: &CanFrame) -> Result<SkinFrame, SkinFrameError> {
    let id = frame.id();
    if frame.is_extended() {
        return Err(SkinFrameError::ExtendedId { id });
    }
    if frame.is_remote() {
        return Err(SkinFrameError::Remote { id });
    }
    let skin_id = SkinId::from_can_id(id).ok_or(SkinFrameError::ExtendedId { id })?;
    if skin_id.class != CLASS_PERIODIC_SKIN && skin_id.class != CLASS_PERIODIC_ANALOG_SENSOR {
        return Err(SkinFrameError::UnknownClass {
            id,
            class: skin_id.class,
        });
    }
    let d = frame.data();
    let Some(&first) = d.first() else {
        return Err(SkinFrameError::WrongDlc {
            id,
            kind: "empty",
            dlc: 0,
            expected: "8 for a head, 6 or 8 for a tail",
        });
    };
    if first & 0x80 == 0 {
        if d.len() != 8 {
            return Err(SkinFrameError::WrongDlc {
                id,
                kind: "head",
                dlc: d.len(),
                expected: "8",
            });
        }
        let mut taxels = [0u8; 7];
        taxels.copy_from_slice(&d[1..8]);
        Ok(SkinFrame::Head {
            id: skin_id,
            taxels,
        })
    } else {
        let diagnostics = match d.len() {
            8 => Some(Diagnostics {
                out_of_range_mask: ((d[6] as u16) << 4) | ((d[7] as u16) >> 4),
                error_flags: d[7] & 0x0F,
            }),
            6 => None,
            n => {
                return Err(SkinFrameError::WrongDlc {
                    id,
                    kind: "tail",
                    dlc: n,
                    expected: "6 or 8",
                })
            }
        };
        let mut taxels = [0u8; 5];
        taxels.copy_from_slice(&d[1..6]);
        Ok(SkinFrame::Tail {
            id: skin_id,
            taxels,
            diagnostics,
        })
    }
}

/// Encodes a fingertip reading as its head and tail frames (8-byte tail with diagnostics, or
/// the old 6-byte tail when `diagnostics` is `None`).
pub fn encode(id: SkinId, raw: &[u8; N_TAXELS], diagnostics: Option<Diagnostics>) -> [CanFrame; 2] {
    let can_id = id.can_id();
    let mut head = [0u8; 8];
    head[0] = 0x40;
    head[1..8].copy_from_slice(&raw[..7]);
    let mut tail = [0u8; 8];
    tail[0] = 0xC0;
    tail[1..6].copy_from_slice(&raw[7..]);
    let tail_len = match diagnostics {
        Some(diag) => {
            let mask = diag.out_of_range_mask & 0x0FFF;
            tail[6] = (mask >> 4) as u8;
            tail[7] = (((mask & 0xF) as u8) << 4) | (diag.error_flags & 0x0F);
            8
        }
        None => 6,
    };
    [
        CanFrame::new(can_id, &head).expect("11-bit id, 8 bytes"),
        CanFrame::new(can_id, &tail[..tail_len]).expect("11-bit id, ≤ 8 bytes"),
    ]
}

/// The board configuration message (`SET_BRD_CFG`, id `0x200 | board`): skin type, transmit
/// period in ms and the no-load value.
pub fn board_config_frame(board: u8, skin_type: u8, period_ms: u8, no_load: u8) -> CanFrame {
    let id = ((CLASS_POLLING_ANALOG_SENSOR as u32) << 8) | (board as u32 & 0xF);
    CanFrame::new(
        id,
        &[CMD_SET_BOARD_CONFIG, skin_type & 0x0F, period_ms, no_load],
    )
    .expect("11-bit id, 4 bytes")
}

/// One complete fingertip reading: the 12 raw values (high = no load, decreasing with
/// pressure; 255 below range, 0 above range).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FingertipReading {
    pub id: SkinId,
    pub raw: [u8; N_TAXELS],
    pub diagnostics: Option<Diagnostics>,
    /// Time of the tail frame (s), when known.
    pub timestamp_s: Option<f64>,
}

/// Counters of what the assembler saw and dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AssemblerStats {
    pub frames: u64,
    pub readings: u64,
    /// Frames that are not valid skin frames (wrong DLC, unknown class, extended, remote).
    pub invalid_frames: u64,
    /// Valid skin frames of fingertips other than the selected one.
    pub other_sources: u64,
    /// Tails with no head before them.
    pub orphan_tails: u64,
    /// Heads overwritten by a second head before their tail came.
    pub replaced_heads: u64,
}

/// Pairs head and tail frames into [`FingertipReading`]s, per (board, triangle).
#[derive(Debug, Clone)]
pub struct FingertipAssembler {
    filter: Option<(u8, u8)>,
    pending: Vec<Option<[u8; 7]>>,
    stats: AssemblerStats,
    last_error: Option<SkinFrameError>,
}

impl FingertipAssembler {
    /// `filter = Some((board, triangle))` keeps only that fingertip; `None` keeps all.
    pub fn new(filter: Option<(u8, u8)>) -> Self {
        Self {
            filter,
            pending: vec![None; 256],
            stats: AssemblerStats::default(),
            last_error: None,
        }
    }

    pub fn stats(&self) -> AssemblerStats {
        self.stats
    }

    /// The most recent decoding error (for messages).
    pub fn last_error(&self) -> Option<&SkinFrameError> {
        self.last_error.as_ref()
    }

    /// Feeds one frame; returns a reading when it completes one. Bad frames are counted.
    pub fn push(&mut self, frame: &CanFrame, timestamp_s: Option<f64>) -> Option<FingertipReading> {
        self.stats.frames += 1;
        let decoded = match decode(frame) {
            Ok(d) => d,
            Err(e) => {
                self.stats.invalid_frames += 1;
                self.last_error = Some(e);
                return None;
            }
        };
        let id = decoded.id();
        if self.filter.is_some_and(|f| f != id.source()) {
            self.stats.other_sources += 1;
            return None;
        }
        let slot = (id.board as usize) << 4 | id.triangle as usize;
        match decoded {
            SkinFrame::Head { taxels, .. } => {
                if self.pending[slot].replace(taxels).is_some() {
                    self.stats.replaced_heads += 1;
                }
                None
            }
            SkinFrame::Tail {
                taxels,
                diagnostics,
                ..
            } => {
                let Some(head) = self.pending[slot].take() else {
                    self.stats.orphan_tails += 1;
                    return None;
                };
                let mut raw = [0u8; N_TAXELS];
                raw[..7].copy_from_slice(&head);
                raw[7..].copy_from_slice(&taxels);
                self.stats.readings += 1;
                Some(FingertipReading {
                    id,
                    raw,
                    diagnostics,
                    timestamp_s,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn decodes_independently_written_frames() {
        // Board 14, triangle 2, class 4: id 0x4E2. Head: 0x40 then taxels 0..6.
        let head = CanFrame::new(0x4E2, &[0x40, 245, 244, 243, 242, 241, 240, 239]).unwrap();
        // Tail: taxels 7..11 = 238..234, mask 0b1000_0000_0001 (taxels 11 and 0), flags no-ack.
        let tail = CanFrame::new(0x4E2, &[0xC0, 238, 237, 236, 235, 234, 0x80, 0x11]).unwrap();
        match decode(&head).unwrap() {
            SkinFrame::Head { id, taxels } => {
                assert_eq!((id.class, id.board, id.triangle), (4, 14, 2));
                assert_eq!(taxels, [245, 244, 243, 242, 241, 240, 239]);
            }
            other => panic!("{other:?}"),
        }
        match decode(&tail).unwrap() {
            SkinFrame::Tail {
                taxels,
                diagnostics: Some(d),
                ..
            } => {
                assert_eq!(taxels, [238, 237, 236, 235, 234]);
                assert_eq!(d.out_of_range_mask, 0x801);
                assert!(d.no_ack() && !d.not_connected());
            }
            other => panic!("{other:?}"),
        }
        let mut asm = FingertipAssembler::new(Some((14, 2)));
        assert!(asm.push(&head, None).is_none());
        let r = asm.push(&tail, Some(1.5)).unwrap();
        assert_eq!(
            r.raw,
            [245, 244, 243, 242, 241, 240, 239, 238, 237, 236, 235, 234]
        );
        assert_eq!(r.timestamp_s, Some(1.5));
    }

    #[test]
    fn old_six_byte_tail_and_class_3_are_accepted() {
        let head = CanFrame::new(0x3A0, &[0x40, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        let tail = CanFrame::new(0x3A0, &[0xC0, 8, 9, 10, 11, 12]).unwrap();
        let mut asm = FingertipAssembler::new(None);
        asm.push(&head, None);
        let r = asm.push(&tail, None).unwrap();
        assert_eq!(r.raw, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        assert_eq!(r.diagnostics, None);
        assert_eq!((r.id.board, r.id.triangle), (10, 0));
    }

    #[test]
    fn bad_frames_are_errors_and_counted() {
        let short_head = CanFrame::new(0x4E0, &[0x40, 1, 2]).unwrap();
        assert!(matches!(
            decode(&short_head),
            Err(SkinFrameError::WrongDlc {
                kind: "head",
                dlc: 3,
                ..
            })
        ));
        let tail7 = CanFrame::new(0x4E0, &[0xC0, 1, 2, 3, 4, 5, 6]).unwrap();
        assert!(matches!(
            decode(&tail7),
            Err(SkinFrameError::WrongDlc { kind: "tail", .. })
        ));
        let unknown = CanFrame::new(0x1E0, &[0x40, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        let err = decode(&unknown).unwrap_err();
        assert!(err.to_string().contains("class 1"), "{err}");
        let ext = CanFrame::new_extended(0x4E0, &[0x40, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        assert!(decode(&ext).is_err());
        let empty = CanFrame::new(0x4E0, &[]).unwrap();
        assert!(decode(&empty).is_err());

        let mut asm = FingertipAssembler::new(Some((14, 0)));
        let [h, t] = encode(
            SkinId {
                class: 4,
                board: 14,
                triangle: 0,
            },
            &[200; 12],
            None,
        );
        let [h_other, _] = encode(
            SkinId {
                class: 4,
                board: 14,
                triangle: 1,
            },
            &[200; 12],
            None,
        );
        asm.push(&t, None); // orphan tail
        asm.push(&short_head, None);
        asm.push(&unknown, None);
        asm.push(&h_other, None);
        asm.push(&h, None);
        asm.push(&h, None); // replaced head
        assert!(asm.push(&t, None).is_some());
        let s = asm.stats();
        assert_eq!(
            (
                s.frames,
                s.readings,
                s.invalid_frames,
                s.other_sources,
                s.orphan_tails,
                s.replaced_heads
            ),
            (7, 1, 2, 1, 1, 1)
        );
    }

    #[test]
    fn board_config_has_documented_layout() {
        let f = board_config_frame(14, 1, 20, 245);
        assert_eq!(f.id(), 0x20E);
        assert_eq!(f.data(), &[0x4D, 1, 20, 245]);
    }

    proptest! {
        #[test]
        fn encode_decode_roundtrip(
            class in prop_oneof![Just(3u8), Just(4u8)],
            board in 0u8..16,
            triangle in 0u8..16,
            raw in proptest::array::uniform12(any::<u8>()),
            mask in 0u16..4096,
            flags in 0u8..16,
            with_diag in any::<bool>(),
        ) {
            let id = SkinId { class, board, triangle };
            prop_assert_eq!(SkinId::from_can_id(id.can_id()), Some(id));
            let diag = with_diag.then_some(Diagnostics { out_of_range_mask: mask, error_flags: flags });
            let [h, t] = encode(id, &raw, diag);
            let mut asm = FingertipAssembler::new(Some((board, triangle)));
            prop_assert!(asm.push(&h, None).is_none());
            let r = asm.push(&t, None).unwrap();
            prop_assert_eq!(r.raw, raw);
            prop_assert_eq!(r.diagnostics, diag);
            prop_assert_eq!(r.id, id);
        }

        #[test]
        fn decode_never_panics(id in 0u32..0x800, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
            let f = CanFrame::new(id, &data).unwrap();
            let _ = decode(&f);
        }
    }
}
