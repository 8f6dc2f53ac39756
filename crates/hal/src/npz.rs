//! A small writer for numpy `.npy` arrays inside an `.npz` (zip) archive, so that every output of
//! the drivers loads with `numpy.load` directly.

use crate::HalError;
use std::io::Write;
use std::path::Path;

/// Element types that can be written as `.npy` arrays.
pub trait NpyElement: Copy {
    /// numpy `descr` string, e.g. `<f4`.
    const DESCR: &'static str;
    fn write_le(self, out: &mut Vec<u8>);
}

macro_rules! npy_element {
    ($t:ty, $descr:expr) => {
        impl NpyElement for $t {
            const DESCR: &'static str = $descr;
            fn write_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
npy_element!(f32, "<f4");
npy_element!(f64, "<f8");
npy_element!(i32, "<i4");
npy_element!(i64, "<i8");
npy_element!(u8, "|u1");
npy_element!(u16, "<u2");
npy_element!(u32, "<u4");

/// Encodes one array as `.npy` version 1.0 bytes. `shape` may be empty (a 0-d scalar).
pub fn npy_bytes<T: NpyElement>(shape: &[usize], data: &[T]) -> Result<Vec<u8>, HalError> {
    let n: usize = shape.iter().product();
    if n != data.len() {
        return Err(HalError::Config(format!(
            "npy array of shape {shape:?} needs {n} values, got {}",
            data.len()
        )));
    }
    let mut out = npy_header(T::DESCR, shape);
    out.reserve(data.len() * std::mem::size_of::<T>());
    for &v in data {
        v.write_le(&mut out);
    }
    Ok(out)
}

/// A 0-d numpy unicode string (`<U n`), e.g. a JSON metadata entry: `np.load(f)["metadata"].item()`.
pub fn npy_string_bytes(text: &str) -> Vec<u8> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = npy_header(&format!("<U{}", chars.len().max(1)), &[]);
    for c in &chars {
        out.extend_from_slice(&(*c as u32).to_le_bytes());
    }
    if chars.is_empty() {
        out.extend_from_slice(&0u32.to_le_bytes());
    }
    out
}

fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_text = match shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // magic (6) + version (2) + header length (2) + dict + '\n' must be a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    dict.extend(std::iter::repeat_n(' ', padding));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Builds an `.npz` archive entry by entry, then writes it to a file.
#[derive(Default)]
pub struct NpzWriter {
    entries: Vec<(String, Vec<u8>)>,
}

impl NpzWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds array `name` (stored as `name.npy`) with the given shape.
    pub fn add<T: NpyElement>(
        &mut self,
        name: &str,
        shape: &[usize],
        data: &[T],
    ) -> Result<&mut Self, HalError> {
        let bytes = npy_bytes(shape, data)?;
        self.entries.push((format!("{name}.npy"), bytes));
        Ok(self)
    }

    /// Adds a 0-d unicode string entry (used for JSON metadata).
    pub fn add_string(&mut self, name: &str, text: &str) -> &mut Self {
        self.entries
            .push((format!("{name}.npy"), npy_string_bytes(text)));
        self
    }

    /// Writes the archive (uncompressed entries, as `numpy.savez` does).
    pub fn write(&self, path: &Path) -> Result<(), HalError> {
        let file = std::fs::File::create(path).map_err(|e| HalError::io(path, e))?;
        let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(self.entries.iter().any(|(_, b)| b.len() > u32::MAX as usize / 2));
        let zip_err = |e: zip::result::ZipError| HalError::Image {
            path: path.display().to_string(),
            reason: format!("cannot write npz: {e}"),
        };
        for (name, bytes) in &self.entries {
            zip.start_file(name.as_str(), options).map_err(zip_err)?;
            zip.write_all(bytes).map_err(|e| HalError::io(path, e))?;
        }
        let mut inner = zip.finish().map_err(zip_err)?;
        inner.flush().map_err(|e| HalError::io(path, e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_parsable() {
        let bytes = npy_bytes(&[2, 3], &[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(header.contains("'descr': '<f4'"));
        assert!(header.contains("'shape': (2, 3)"));
        assert!(header.ends_with('\n'));
        assert_eq!(bytes.len(), 10 + header_len + 24);
        assert_eq!(&bytes[10 + header_len..10 + header_len + 4], &1.0f32.to_le_bytes());
    }

    #[test]
    fn one_dim_shape_has_trailing_comma_and_wrong_length_is_refused() {
        let bytes = npy_bytes(&[3], &[1i32, 2, 3]).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("'shape': (3,)"));
        assert!(npy_bytes(&[2, 2], &[1i32, 2, 3]).is_err());
    }

    #[test]
    fn npz_roundtrips_through_zip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.npz");
        let mut w = NpzWriter::new();
        w.add("x", &[2], &[1.5f64, 2.5]).unwrap();
        w.add_string("metadata", "{\"a\":1}");
        w.write(&path).unwrap();
        let mut archive = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        let names: Vec<String> = (0..archive.len())
            .map(|i| archive.by_index(i).unwrap().name().unwrap().to_string())
            .collect();
        assert!(names.contains(&"x.npy".to_string()));
        assert!(names.contains(&"metadata.npy".to_string()));
        let mut entry = archive.by_name("x.npy").unwrap();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        assert_eq!(&bytes[bytes.len() - 8..], &2.5f64.to_le_bytes());
    }
}
