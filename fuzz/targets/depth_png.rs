//! 16-bit PNG depth frames (`decode_depth_png`, as `read_depth_png` reads a file): any bytes.

use activetouch_vision::io::decode_depth_png;

pub fn run(data: &[u8]) {
    if let Ok(depth) = decode_depth_png(data, std::path::Path::new("fuzz.png")) {
        assert_eq!(depth.to_u16_mm().len(), depth.width() * depth.height());
    }
}
