//! Collection journals (`journal::decode`, as `collect` reads one to resume): any bytes; the
//! valid prefix holds exactly the records read.

use activetouch_workflow::journal::decode;

pub fn run(data: &[u8]) {
    if let Ok((header, records, valid_len)) = decode(std::path::Path::new("fuzz.journal"), data) {
        assert!(valid_len <= data.len());
        for (i, record) in records.iter().enumerate() {
            assert_eq!(record.index, i as u64);
            assert_eq!(record.tap.n_samples(), header.n_samples);
            assert_eq!(record.tap.n_dims(), header.n_dims);
        }
    }
}
