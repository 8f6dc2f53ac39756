//! TacTip camera frames as a PNG sequence is read (`GrayFrame::decode_png`): any bytes; a
//! decoded frame's pixels match its size.

use activetouch_hal::tactip::GrayFrame;

pub fn run(data: &[u8]) {
    if let Ok(frame) = GrayFrame::decode_png(data) {
        assert_eq!(frame.pixels().len(), frame.width() * frame.height());
    }
}
