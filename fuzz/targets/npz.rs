//! `.npz` archives (zip of `.npy` entries, stored or deflated) as `read_npz` reads a file.

use activetouch_perception::npy::read_npz_from;

pub fn run(data: &[u8]) {
    let _ = read_npz_from(std::io::Cursor::new(data), "fuzz.npz");
}
