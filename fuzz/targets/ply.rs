//! PLY point clouds (`decode_ply_points`, as `read_ply_points` reads a file): any bytes.

use activetouch_vision::io::decode_ply_points;

pub fn run(data: &[u8]) {
    let _ = decode_ply_points(data, std::path::Path::new("fuzz.ply"));
}
