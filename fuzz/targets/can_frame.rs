//! Fuzzes the iCub CAN decoding of activetouch-hal: arbitrary bytes as CAN frames (id, DLC,
//! payload) through the decoder and the head/tail assembler, and as text through the candump
//! line parser. None of them may panic.

use activetouch_hal::icub::{decode, parse_line, CanFrame, CandumpReplay, FingertipAssembler};

pub fn run(data: &[u8]) {
    let mut assembler = FingertipAssembler::new(None);
    let mut rest = data;
    while rest.len() >= 3 {
        let id = u16::from_le_bytes([rest[0], rest[1]]) as u32;
        let extended = id & 0x8000 != 0;
        let len = (rest[2] as usize % 9).min(rest.len() - 3);
        let payload = &rest[3..3 + len];
        let frame = if extended {
            CanFrame::new_extended(id, payload)
        } else {
            CanFrame::new(id & 0x7FF, payload)
        };
        if let Some(frame) = frame {
            let _ = decode(&frame);
            let _ = assembler.push(&frame, None);
        }
        rest = &rest[3 + len..];
    }
    if let Ok(text) = std::str::from_utf8(data) {
        for line in text.lines() {
            let _ = parse_line(line);
        }
        let _ = CandumpReplay::from_text("fuzz", text);
    }
}
