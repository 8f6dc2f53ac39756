//! TOML setup files (`Setup::parse`, as `--setup` reads them): any text.

use activetouch_workflow::Setup;

pub fn run(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Setup::parse(text, "fuzz.toml");
    }
}
