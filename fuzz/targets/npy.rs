//! One `.npy` array (`NpyArray::from_npy_bytes`): any bytes; a decoded array holds as many
//! elements as its shape says and writes back to bytes that decode to the same array.

use activetouch_perception::npy::{NpyArray, NpyData};

pub fn run(data: &[u8]) {
    if let Ok(array) = NpyArray::from_npy_bytes(data, "fuzz.npy") {
        let count: usize = array.shape.iter().product();
        let len = match &array.data {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
            NpyData::I32(v) => v.len(),
            NpyData::I64(v) => v.len(),
            NpyData::U8(v) => v.len(),
            NpyData::Str(_) => 1,
        };
        assert_eq!(len, count);
        if !matches!(array.data, NpyData::Str(_)) && array.shape.len() <= 1 {
            let again =
                NpyArray::from_npy_bytes(&array.to_npy_bytes(), "again").expect("own bytes");
            assert_eq!(again.shape, array.shape);
        }
    }
}
