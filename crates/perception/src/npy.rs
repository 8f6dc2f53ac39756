//! A minimal reader/writer of the numpy `.npy` format (v1.0 header, little-endian, C order on
//! write; v1/v2/v3 headers, either byte order and C or Fortran order on read — arrays that came
//! through MATLAB, `scipy.io.loadmat`, are Fortran-ordered) and of `.npz` archives (a zip of
//! `.npy` entries), for the array types this project stores: `f32`, `f64`, `i32`, `i64` (read
//! only), `u8` and a 0-d unicode string. On read, the other integer widths widen exactly: `i1`,
//! `i2`, `u2` to `i32`, `u4` and `u8` (below 2⁶³) to `i64`.
//!
//! Written by hand because the format is small and we want exact control over dtypes; the zip
//! container uses the `zip` crate.

use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};
use std::path::Path;

use crate::PerceptionError;

const MAGIC: &[u8] = b"\x93NUMPY";

/// The data of one array.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    U8(Vec<u8>),
    /// A numpy unicode (`<U n`) array; only 0-d (a single string) is supported.
    Str(String),
}

/// One array: shape (C order) and data.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    pub shape: Vec<usize>,
    pub data: NpyData,
}

impl NpyArray {
    pub fn new(shape: Vec<usize>, data: NpyData) -> Self {
        Self { shape, data }
    }

    pub fn dtype_name(&self) -> &'static str {
        match self.data {
            NpyData::F32(_) => "float32",
            NpyData::F64(_) => "float64",
            NpyData::I32(_) => "int32",
            NpyData::I64(_) => "int64",
            NpyData::U8(_) => "uint8",
            NpyData::Str(_) => "unicode string",
        }
    }

    fn descr(&self) -> String {
        match &self.data {
            NpyData::F32(_) => "<f4".into(),
            NpyData::F64(_) => "<f8".into(),
            NpyData::I32(_) => "<i4".into(),
            NpyData::I64(_) => "<i8".into(),
            NpyData::U8(_) => "|u1".into(),
            NpyData::Str(s) => format!("<U{}", s.chars().count().max(1)),
        }
    }

    /// Serialises to `.npy` bytes (format v1.0).
    pub fn to_npy_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.npy_len());
        self.write_npy(&mut out)
            .expect("writing into a Vec cannot fail");
        out
    }

    /// The `.npy` header (magic, version, length, the dict padded so that the data start on a
    /// multiple of 64 bytes).
    fn npy_header(&self) -> Vec<u8> {
        let shape = match (&self.data, self.shape.len()) {
            (NpyData::Str(_), _) => "()".to_string(),
            (_, 1) => format!("({},)", self.shape[0]),
            _ => format!(
                "({})",
                self.shape
                    .iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let mut header = format!(
            "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
            self.descr(),
            shape
        );
        // Pad with spaces so that magic + version + len + header + '\n' is a multiple of 64.
        let unpadded = MAGIC.len() + 2 + 2 + header.len() + 1;
        header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
        header.push('\n');
        let mut out = Vec::with_capacity(header.len() + 10);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out
    }

    /// Length in bytes of [`NpyArray::to_npy_bytes`].
    pub fn npy_len(&self) -> usize {
        self.npy_header().len() + self.byte_len()
    }

    /// Writes the `.npy` bytes to `w` a block at a time (no copy of the whole array).
    pub fn write_npy<W: Write>(&self, w: &mut W) -> std::io::Result<()> {
        fn write_le<W: Write, T: Copy, const N: usize>(
            w: &mut W,
            values: &[T],
            le: impl Fn(T) -> [u8; N],
        ) -> std::io::Result<()> {
            let mut block = Vec::with_capacity(N * 8192);
            for chunk in values.chunks(8192) {
                block.clear();
                chunk.iter().for_each(|&x| block.extend_from_slice(&le(x)));
                w.write_all(&block)?;
            }
            Ok(())
        }
        w.write_all(&self.npy_header())?;
        match &self.data {
            NpyData::F32(v) => write_le(w, v, f32::to_le_bytes),
            NpyData::F64(v) => write_le(w, v, f64::to_le_bytes),
            NpyData::I32(v) => write_le(w, v, i32::to_le_bytes),
            NpyData::I64(v) => write_le(w, v, i64::to_le_bytes),
            NpyData::U8(v) => w.write_all(v),
            NpyData::Str(s) => {
                if s.is_empty() {
                    w.write_all(&[0; 4])?;
                }
                let chars: Vec<char> = s.chars().collect();
                write_le(w, &chars, |c| (c as u32).to_le_bytes())
            }
        }
    }

    fn byte_len(&self) -> usize {
        match &self.data {
            NpyData::F32(v) => v.len() * 4,
            NpyData::F64(v) => v.len() * 8,
            NpyData::I32(v) => v.len() * 4,
            NpyData::I64(v) => v.len() * 8,
            NpyData::U8(v) => v.len(),
            NpyData::Str(s) => 4 * s.chars().count().max(1),
        }
    }

    /// Parses `.npy` bytes; `what` names the entry in error messages.
    pub fn from_npy_bytes(bytes: &[u8], what: &str) -> Result<Self, String> {
        if bytes.len() < 10 || &bytes[..6] != MAGIC {
            return Err(format!("{what}: not a .npy array (bad magic)"));
        }
        let (header_len, start): (usize, usize) = match bytes[6] {
            1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
            2 | 3 => {
                if bytes.len() < 12 {
                    return Err(format!("{what}: truncated .npy header"));
                }
                (
                    u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                    12,
                )
            }
            v => return Err(format!("{what}: unsupported .npy format version {v}")),
        };
        let end = start
            .checked_add(header_len)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| format!("{what}: truncated .npy header"))?;
        let header = std::str::from_utf8(&bytes[start..end])
            .map_err(|_| format!("{what}: .npy header is not text"))?;
        let descr = dict_value(header, "descr")
            .ok_or_else(|| format!("{what}: .npy header has no 'descr'"))?;
        let descr = descr.trim_matches(|c| c == '\'' || c == '"');
        let fortran = match dict_value(header, "fortran_order").map(str::trim) {
            Some("False") => false,
            Some("True") => true,
            Some(other) => return Err(format!("{what}: bad 'fortran_order' value {other}")),
            None => return Err(format!("{what}: .npy header has no 'fortran_order'")),
        };
        let shape_text = dict_value(header, "shape")
            .ok_or_else(|| format!("{what}: .npy header has no 'shape'"))?;
        let shape: Vec<usize> = shape_text
            .trim()
            .trim_start_matches('(')
            .trim_end_matches(')')
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<usize>()
                    .map_err(|_| format!("{what}: bad shape entry '{s}'"))
            })
            .collect::<Result<_, _>>()?;
        let count = shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .ok_or_else(|| format!("{what}: shape {shape:?} is too large"))?;
        let body = &bytes[end..];
        let need = |size: usize| -> Result<(), String> {
            match count.checked_mul(size) {
                Some(n) if n <= body.len() => Ok(()),
                _ => Err(format!(
                    "{what}: truncated data: shape {shape:?} of {descr} needs {} bytes, found {}",
                    count.saturating_mul(size),
                    body.len()
                )),
            }
        };
        // '<' little-endian, '>' big-endian, '|' not applicable, '=' native (little here)
        let (little, code) = match descr.as_bytes().first() {
            Some(b'<' | b'|' | b'=') => (true, &descr[1..]),
            Some(b'>') => (false, &descr[1..]),
            _ => (true, descr),
        };
        fn numbers<const N: usize, T>(
            body: &[u8],
            count: usize,
            little: bool,
            from_le: fn([u8; N]) -> T,
            from_be: fn([u8; N]) -> T,
        ) -> Vec<T> {
            let convert = if little { from_le } else { from_be };
            body[..N * count]
                .chunks_exact(N)
                .map(|c| convert(c.try_into().expect("N bytes")))
                .collect()
        }
        let mut data =
            match code {
                "f4" => {
                    need(4)?;
                    NpyData::F32(numbers(
                        body,
                        count,
                        little,
                        f32::from_le_bytes,
                        f32::from_be_bytes,
                    ))
                }
                "f8" => {
                    need(8)?;
                    NpyData::F64(numbers(
                        body,
                        count,
                        little,
                        f64::from_le_bytes,
                        f64::from_be_bytes,
                    ))
                }
                "i4" => {
                    need(4)?;
                    NpyData::I32(numbers(
                        body,
                        count,
                        little,
                        i32::from_le_bytes,
                        i32::from_be_bytes,
                    ))
                }
                "i8" => {
                    need(8)?;
                    NpyData::I64(numbers(
                        body,
                        count,
                        little,
                        i64::from_le_bytes,
                        i64::from_be_bytes,
                    ))
                }
                "u1" => {
                    need(1)?;
                    NpyData::U8(body[..count].to_vec())
                }
                // narrower and unsigned integers widen exactly to the next type stored here
                "i1" => {
                    need(1)?;
                    NpyData::I32(body[..count].iter().map(|&b| i32::from(b as i8)).collect())
                }
                "i2" => {
                    need(2)?;
                    let v: Vec<i16> =
                        numbers(body, count, little, i16::from_le_bytes, i16::from_be_bytes);
                    NpyData::I32(v.into_iter().map(i32::from).collect())
                }
                "u2" => {
                    need(2)?;
                    let v: Vec<u16> =
                        numbers(body, count, little, u16::from_le_bytes, u16::from_be_bytes);
                    NpyData::I32(v.into_iter().map(i32::from).collect())
                }
                "u4" => {
                    need(4)?;
                    let v: Vec<u32> =
                        numbers(body, count, little, u32::from_le_bytes, u32::from_be_bytes);
                    NpyData::I64(v.into_iter().map(i64::from).collect())
                }
                "u8" => {
                    need(8)?;
                    let v: Vec<u64> =
                        numbers(body, count, little, u64::from_le_bytes, u64::from_be_bytes);
                    let v: Result<Vec<i64>, _> = v.into_iter().map(i64::try_from).collect();
                    NpyData::I64(v.map_err(|_| {
                        format!("{what}: uint64 values above 2^63 are not supported")
                    })?)
                }
                c if c.starts_with('U') => {
                    let n: usize = c[1..]
                        .parse()
                        .map_err(|_| format!("{what}: bad unicode dtype '{descr}'"))?;
                    if count != 1 {
                        return Err(format!(
                        "{what}: only a single unicode string is supported, got shape {shape:?}"
                    ));
                    }
                    let width = n
                        .checked_mul(4)
                        .ok_or_else(|| format!("{what}: unicode dtype '{descr}' is too wide"))?;
                    need(width)?;
                    let mut s = String::new();
                    for code in numbers(body, n, little, u32::from_le_bytes, u32::from_be_bytes) {
                        if code == 0 {
                            break;
                        }
                        s.push(char::from_u32(code).ok_or_else(|| {
                            format!("{what}: invalid unicode code point {code:#x}")
                        })?);
                    }
                    NpyData::Str(s)
                }
                _ => {
                    return Err(format!(
                        "{what}: unsupported dtype '{descr}' (floats f4, f8; integers i1–i8, \
                         u1–u8; or a unicode string)"
                    ))
                }
            };
        if fortran && shape.len() > 1 {
            data = match data {
                NpyData::F32(v) => NpyData::F32(fortran_to_c(&v, &shape)),
                NpyData::F64(v) => NpyData::F64(fortran_to_c(&v, &shape)),
                NpyData::I32(v) => NpyData::I32(fortran_to_c(&v, &shape)),
                NpyData::I64(v) => NpyData::I64(fortran_to_c(&v, &shape)),
                NpyData::U8(v) => NpyData::U8(fortran_to_c(&v, &shape)),
                d @ NpyData::Str(_) => d,
            };
        }
        Ok(Self { shape, data })
    }
}

/// The elements of a Fortran-order (column-major) array of `shape` in C (row-major) order:
/// the C-order element at index `(i_0, …, i_{n−1})` sits at `Σ i_k · Π_{j<k} shape_j` in `f`.
fn fortran_to_c<T: Copy>(f: &[T], shape: &[usize]) -> Vec<T> {
    let mut strides = vec![1usize; shape.len()];
    for k in 1..shape.len() {
        strides[k] = strides[k - 1] * shape[k - 1];
    }
    let mut out = Vec::with_capacity(f.len());
    if f.is_empty() {
        return out;
    }
    let (last, inner_stride) = (shape.len() - 1, strides[shape.len() - 1]);
    let mut index = vec![0usize; shape.len()];
    loop {
        // the last (fastest in C order) axis in one run
        let base: usize = index[..last].iter().zip(&strides).map(|(i, s)| i * s).sum();
        out.extend((0..shape[last]).map(|i| f[base + i * inner_stride]));
        // odometer over the other axes, last of them fastest
        let mut k = last;
        loop {
            if k == 0 {
                return out;
            }
            k -= 1;
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
}

/// Extracts the text of a value from a Python dict literal like numpy writes.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[pos + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    if rest.starts_with('(') {
        let close = rest.find(')')?;
        Some(&rest[..=close])
    } else {
        let end = rest.find([',', '}']).unwrap_or(rest.len());
        Some(rest[..end].trim())
    }
}

/// Writes the arrays as an uncompressed `.npz` (entries `<name>.npy`, in the given order).
pub fn write_npz(path: &Path, arrays: &[(&str, NpyArray)]) -> Result<(), PerceptionError> {
    let io_err = |source| PerceptionError::Io {
        path: path.display().to_string(),
        source,
    };
    let zip_err = |e: zip::result::ZipError| PerceptionError::File {
        path: path.display().to_string(),
        reason: format!("writing zip archive: {e}"),
    };
    // zip errors travel through the io::Error of the atomic write, and are told apart again
    let mut zip_failure = None;
    let written = crate::atomic::write_with(path, |out| {
        let mut zip = zip::ZipWriter::new(&mut *out);
        let add = || -> Result<(), zip::result::ZipError> {
            for (name, array) in arrays {
                let options = zip::write::SimpleFileOptions::default()
                    .compression_method(zip::CompressionMethod::Stored)
                    .large_file(array.npy_len() as u64 >= u32::MAX as u64);
                zip.start_file(format!("{name}.npy"), options)?;
                array.write_npy(&mut zip)?;
            }
            zip.finish()?;
            Ok(())
        };
        add().map_err(|e| match e {
            zip::result::ZipError::Io(e) => e,
            other => {
                let message = other.to_string();
                zip_failure = Some(other);
                std::io::Error::other(message)
            }
        })?;
        out.flush()
    });
    match (written, zip_failure) {
        (Ok(()), _) => Ok(()),
        (Err(_), Some(zip)) => Err(zip_err(zip)),
        (Err(e), None) => Err(io_err(e)),
    }
}

/// Reads every `.npy` entry of an `.npz` (stored or deflated) into a map keyed by the entry name
/// without `.npy`.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, NpyArray>, PerceptionError> {
    let file = std::fs::File::open(path).map_err(|source| PerceptionError::Io {
        path: path.display().to_string(),
        source,
    })?;
    read_npz_from(std::io::BufReader::new(file), &path.display().to_string())
}

/// As [`read_npz`], from any reader; `name` is used in error messages.
pub fn read_npz_from<R: Read + Seek>(
    reader: R,
    name: &str,
) -> Result<BTreeMap<String, NpyArray>, PerceptionError> {
    let file_err = |reason: String| PerceptionError::File {
        path: name.to_string(),
        reason,
    };
    let mut zip = zip::ZipArchive::new(reader).map_err(|e| {
        file_err(format!(
            "not a readable .npz (zip) archive ({e}); the file may be truncated"
        ))
    })?;
    let mut out = BTreeMap::new();
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| file_err(format!("zip entry {i}: {e}")))?;
        let entry_name = entry
            .name()
            .map_err(|e| file_err(format!("zip entry {i} name: {e}")))?
            .to_string();
        let Some(key) = entry_name.strip_suffix(".npy") else {
            continue;
        };
        // The stated size is the archive's claim: refused if it cannot fit in memory, and
        // never exceeded (a deflate stream may inflate far beyond its file).
        let declared = entry.size();
        if let Some(available) = crate::model::available_memory_bytes() {
            if declared > available {
                return Err(file_err(format!(
                    "entry '{entry_name}' declares {declared} bytes uncompressed, more than the                      {available} bytes of memory available"
                )));
            }
        }
        // room up front (capped, and only if it can be had), instead of growing by doubling
        let mut bytes = Vec::new();
        let _ = bytes.try_reserve_exact(declared.min(1 << 28) as usize);
        (&mut entry)
            .take(declared.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|e| file_err(format!("reading entry '{entry_name}': {e}")))?;
        if bytes.len() as u64 > declared {
            return Err(file_err(format!(
                "entry '{entry_name}' holds more data than the {declared} bytes its header states"
            )));
        }
        let array =
            NpyArray::from_npy_bytes(&bytes, &format!("entry '{key}'")).map_err(file_err)?;
        out.insert(key.to_string(), array);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_64_aligned_and_round_trips() {
        let arrays = [
            NpyArray::new(
                vec![2, 3],
                NpyData::F32(vec![1.0, 2.0, 3.0, 4.0, 5.0, -6.5]),
            ),
            NpyArray::new(vec![3], NpyData::I32(vec![1, -2, 3])),
            NpyArray::new(vec![0], NpyData::F64(vec![])),
            NpyArray::new(vec![], NpyData::Str("{\"a\": \"µm ☃\"}".into())),
            NpyArray::new(vec![4], NpyData::U8(vec![1, 2, 3, 255])),
        ];
        for a in arrays {
            let bytes = a.to_npy_bytes();
            let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
            assert_eq!((10 + header_len) % 64, 0);
            assert_eq!(bytes.len(), a.npy_len());
            assert_eq!(NpyArray::from_npy_bytes(&bytes, "t").unwrap(), a);
        }
    }

    /// `.npy` bytes as numpy writes them, with any header text.
    fn npy(header: &str, body: &[u8]) -> Vec<u8> {
        let mut h = header.to_string();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
        h.push('\n');
        let mut bytes = MAGIC.to_vec();
        bytes.extend([1, 0]);
        bytes.extend((h.len() as u16).to_le_bytes());
        bytes.extend(h.as_bytes());
        bytes.extend(body);
        bytes
    }

    #[test]
    fn fortran_order_big_endian_and_narrow_integer_arrays_read_as_stored_types() {
        // a = [[0, 1, 2], [10, 11, 12]] (shape 2 × 3), stored column by column
        let column_major = [0.0f32, 10.0, 1.0, 11.0, 2.0, 12.0];
        let le: Vec<u8> = column_major.iter().flat_map(|v| v.to_le_bytes()).collect();
        let f = npy(
            "{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }",
            &le,
        );
        let a = NpyArray::from_npy_bytes(&f, "t").unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, NpyData::F32(vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]));
        // three dims: element (i, j, k) = 100 i + 10 j + k, shape 2 × 3 × 4, column-major
        let mut cm = Vec::new();
        for k in 0..4 {
            for j in 0..3 {
                for i in 0..2 {
                    cm.push(100 * i + 10 * j + k);
                }
            }
        }
        let be: Vec<u8> = cm.iter().flat_map(|v: &i32| v.to_be_bytes()).collect();
        let f = npy(
            "{'descr': '>i4', 'fortran_order': True, 'shape': (2, 3, 4), }",
            &be,
        );
        let a = NpyArray::from_npy_bytes(&f, "t").unwrap();
        let want: Vec<i32> = (0..2)
            .flat_map(|i| (0..3).flat_map(move |j| (0..4).map(move |k| 100 * i + 10 * j + k)))
            .collect();
        assert_eq!(a.data, NpyData::I32(want));
        let be: Vec<u8> = [1.5f64, -2.25]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let b = npy(
            "{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }",
            &be,
        );
        let b = NpyArray::from_npy_bytes(&b, "t").unwrap();
        assert_eq!(b.data, NpyData::F64(vec![1.5, -2.25]));
        // other integer widths widen exactly
        let i2: Vec<u8> = [-3i16, 300].iter().flat_map(|v| v.to_le_bytes()).collect();
        let i2 = npy(
            "{'descr': '<i2', 'fortran_order': False, 'shape': (2,), }",
            &i2,
        );
        let i2 = NpyArray::from_npy_bytes(&i2, "t").unwrap();
        assert_eq!(i2.data, NpyData::I32(vec![-3, 300]));
        let u2: Vec<u8> = [65535u16, 7].iter().flat_map(|v| v.to_be_bytes()).collect();
        let u2 = npy(
            "{'descr': '>u2', 'fortran_order': False, 'shape': (2,), }",
            &u2,
        );
        assert_eq!(
            NpyArray::from_npy_bytes(&u2, "t").unwrap().data,
            NpyData::I32(vec![65535, 7])
        );
        let u8_big = npy(
            "{'descr': '<u8', 'fortran_order': False, 'shape': (1,), }",
            &u64::MAX.to_le_bytes(),
        );
        let err = NpyArray::from_npy_bytes(&u8_big, "t").unwrap_err();
        assert!(err.contains("above 2^63"), "{err}");
        let bad = npy(
            "{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }",
            &[0; 16],
        );
        let err = NpyArray::from_npy_bytes(&bad, "entry 'x'").unwrap_err();
        assert!(err.contains("unsupported dtype '<c16'"), "{err}");
    }

    proptest::proptest! {
        /// A Fortran-order array of any shape reads back as the C-order array numpy would
        /// give: element (i_0, …, i_n) is the same wherever it was stored.
        #[test]
        fn fortran_order_reads_as_its_c_order_transpose(
            shape in proptest::collection::vec(1usize..5, 1..5)
        ) {
            let count: usize = shape.iter().product();
            // value = its own multi-index in mixed radix, so a misplaced element is caught
            let c_value = |flat: usize| flat as i32;
            let mut f_order = vec![0i32; count];
            for flat in 0..count {
                // C-order multi-index of `flat`
                let (mut rest, mut index) = (flat, vec![0usize; shape.len()]);
                for k in (0..shape.len()).rev() {
                    index[k] = rest % shape[k];
                    rest /= shape[k];
                }
                // its Fortran-order offset
                let (mut offset, mut stride) = (0, 1);
                for k in 0..shape.len() {
                    offset += index[k] * stride;
                    stride *= shape[k];
                }
                f_order[offset] = c_value(flat);
            }
            let body: Vec<u8> = f_order.iter().flat_map(|v| v.to_le_bytes()).collect();
            let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            let header = format!(
                "{{'descr': '<i4', 'fortran_order': True, 'shape': ({},), }}",
                dims.join(", ")
            );
            let a = NpyArray::from_npy_bytes(&npy(&header, &body), "t").unwrap();
            proptest::prop_assert_eq!(&a.shape, &shape);
            proptest::prop_assert_eq!(a.data, NpyData::I32((0..count).map(c_value).collect()));
        }
    }

    #[test]
    fn npz_written_block_by_block_reads_back_exactly() {
        // longer than one write block, with values whose bytes differ
        let values: Vec<f64> = (0..20_000).map(|i| f64::from(i) * -0.37 + 1e-300).collect();
        let ints: Vec<i64> = (0..9_000).map(|i| i64::from(i) * 1_000_003 - 7).collect();
        let loglik = NpyArray::new(vec![4, 5_000], NpyData::F64(values));
        let labels = NpyArray::new(vec![9_000], NpyData::I64(ints));
        let dir = std::env::temp_dir().join(format!("npz-blocks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("blocks.npz");
        write_npz(
            &path,
            &[("loglik", loglik.clone()), ("labels", labels.clone())],
        )
        .unwrap();
        let back = read_npz(&path).unwrap();
        assert_eq!(back["loglik"], loglik);
        assert_eq!(back["labels"], labels);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncated_data_is_refused() {
        let a = NpyArray::new(vec![4], NpyData::F64(vec![1.0; 4]));
        let bytes = a.to_npy_bytes();
        let e = NpyArray::from_npy_bytes(&bytes[..bytes.len() - 3], "x").unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        assert!(NpyArray::from_npy_bytes(b"garbage!!!!!", "x").is_err());
    }
}
