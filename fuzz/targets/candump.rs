//! candump logs (`candump -L` lines) as `CandumpReplay` reads a file: any text, line by line.

use activetouch_hal::icub::{parse_line, CandumpReplay};

pub fn run(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let replay = CandumpReplay::from_text("fuzz.log", &text);
    assert!(replay.errors().len() <= CandumpReplay::MAX_KEPT_ERRORS);
    assert!(replay.n_frames() + replay.corrupt_lines() <= text.lines().count());
    for line in text.lines().take(64) {
        let _ = parse_line(line);
    }
}
