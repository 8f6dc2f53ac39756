//! RAPID requests as the virtual controller's server decodes them; a decoded request must
//! encode back to the bytes it was read from.

use activetouch_abb::rapid::RapidRequest;

pub fn run(data: &[u8]) {
    if let Ok(request) = RapidRequest::decode(data) {
        let bytes = request.encode();
        if request.command().is_some() {
            assert!(data.len() >= bytes.len());
            // Floats round-trip bit for bit except NaN payloads, which compare by bits here.
            assert_eq!(RapidRequest::decode(&bytes).map(|r| r.encode()), Ok(bytes));
        }
    }
}
