//! CDR (OMG XCDR version 1, little-endian) as ROS 2's rmw layers put it on the wire and rosbag2
//! stores it: a 4-byte encapsulation header `00 01 00 00` (`CDR_LE`, options 0), then the
//! message's fields in declaration order, each primitive aligned to its own size (at most 8)
//! counted from the first byte after the header. Strings are a `u32` length that includes the
//! terminating NUL, the bytes and the NUL; sequences (`T[]`) a `u32` element count and the
//! elements; fixed arrays (`T[N]`) the elements alone. Nested messages add no padding of their own.

use thiserror::Error;

/// The encapsulation header of little-endian plain CDR (XCDR1), as rmw writes it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a CDR buffer could not be decoded. Every variant names where in the message it happened.
#[derive(Debug, Error, PartialEq)]
pub enum CdrError {
    #[error("CDR buffer of {0} bytes is shorter than the 4-byte encapsulation header")]
    NoHeader(usize),
    #[error(
        "unsupported CDR encapsulation {0:02x?}: only little-endian plain CDR (00 01) is read"
    )]
    Encapsulation([u8; 2]),
    #[error("CDR buffer ends at byte {at} while reading `{field}` ({needed} more bytes needed)")]
    Truncated {
        field: &'static str,
        at: usize,
        needed: usize,
    },
    #[error("`{field}`: string is not NUL-terminated or has length 0")]
    StringTerminator { field: &'static str },
    #[error("`{field}`: string is not UTF-8")]
    StringUtf8 { field: &'static str },
    #[error("`{field}`: bool byte is {value}, not 0 or 1")]
    Bool { field: &'static str, value: u8 },
    #[error("`{field}`: {message}")]
    Invalid {
        field: &'static str,
        message: String,
    },
    #[error("{0} bytes left over after the message")]
    TrailingBytes(usize),
}

/// Writes one CDR message: the header on creation, then fields in declaration order.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

macro_rules! write_primitive {
    ($($name:ident: $t:ty),*) => {$(
        pub fn $name(&mut self, v: $t) {
            self.align(std::mem::size_of::<$t>());
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    )*};
}

impl CdrWriter {
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    pub fn with_capacity(bytes: usize) -> Self {
        let mut buf = Vec::with_capacity(bytes + 4);
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    /// A writer into `buffer`'s allocation (its contents dropped), so a caller encoding many
    /// messages allocates once.
    pub fn with_buffer(mut buffer: Vec<u8>) -> Self {
        buffer.clear();
        buffer.extend_from_slice(&CDR_LE_HEADER);
        Self { buf: buffer }
    }

    /// Pads with zeros to a multiple of `n` bytes from the end of the header.
    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    write_primitive!(u8: u8, i8: i8, u16: u16, i16: i16, u32: u32, i32: i32, u64: u64, i64: i64, f32: f32, f64: f64);

    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A sequence length (`T[]`), before its elements.
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(n as u32);
    }

    pub fn f64_seq(&mut self, values: &[f64]) {
        self.sequence_len(values.len());
        if !values.is_empty() {
            self.align(8);
        }
        // Written into place, not pushed one by one: the compiler makes this a plain copy.
        let start = self.buf.len();
        self.buf.resize(start + 8 * values.len(), 0);
        for (out, v) in self.buf[start..].chunks_exact_mut(8).zip(values) {
            out.copy_from_slice(&v.to_le_bytes());
        }
    }

    pub fn f32_seq(&mut self, values: &[f32]) {
        self.sequence_len(values.len());
        let start = self.buf.len();
        self.buf.resize(start + 4 * values.len(), 0);
        for (out, v) in self.buf[start..].chunks_exact_mut(4).zip(values) {
            out.copy_from_slice(&v.to_le_bytes());
        }
    }

    pub fn bytes_seq(&mut self, values: &[u8]) {
        self.sequence_len(values.len());
        self.buf.extend_from_slice(values);
    }

    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR message; every read checks the bounds, so no input makes it panic.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
}

macro_rules! read_primitive {
    ($($name:ident: $t:ty),*) => {$(
        pub fn $name(&mut self, field: &'static str) -> Result<$t, CdrError> {
            const N: usize = std::mem::size_of::<$t>();
            self.align(N, field)?;
            let bytes = self.take(N, field)?;
            Ok(<$t>::from_le_bytes(bytes.try_into().expect("took N bytes")))
        }
    )*};
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and positions the reader after it.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        if buf.len() < 4 {
            return Err(CdrError::NoHeader(buf.len()));
        }
        if buf[0..2] != CDR_LE_HEADER[0..2] {
            return Err(CdrError::Encapsulation([buf[0], buf[1]]));
        }
        Ok(Self {
            data: &buf[4..],
            pos: 0,
        })
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], CdrError> {
        let left = self.data.len() - self.pos;
        if n > left {
            return Err(CdrError::Truncated {
                field,
                at: self.pos + 4,
                needed: n - left,
            });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn align(&mut self, n: usize, field: &'static str) -> Result<(), CdrError> {
        let pad = (n - self.pos % n) % n;
        self.take(pad, field).map(|_| ())
    }

    read_primitive!(u8: u8, i8: i8, u16: u16, i16: i16, u32: u32, i32: i32, u64: u64, i64: i64, f32: f32, f64: f64);

    pub fn bool(&mut self, field: &'static str) -> Result<bool, CdrError> {
        match self.take(1, field)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(CdrError::Bool { field, value }),
        }
    }

    pub fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let n = self.u32(field)? as usize;
        let bytes = self.take(n, field)?;
        let Some((&0, text)) = bytes.split_last() else {
            return Err(CdrError::StringTerminator { field });
        };
        String::from_utf8(text.to_vec()).map_err(|_| CdrError::StringUtf8 { field })
    }

    /// A sequence length, checked against the bytes left for elements of `min_size` bytes each,
    /// so a corrupt length cannot ask for a huge allocation.
    pub fn sequence_len(
        &mut self,
        field: &'static str,
        min_size: usize,
    ) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        let left = self.data.len() - self.pos;
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(CdrError::Truncated {
                field,
                at: self.pos + 4,
                needed: n.saturating_mul(min_size.max(1)) - left,
            });
        }
        Ok(n)
    }

    pub fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.u32(field)? as usize;
        if n > 0 {
            self.align(8, field)?;
        }
        let bytes = self.take(n.saturating_mul(8), field)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }

    pub fn f32_seq(&mut self, field: &'static str) -> Result<Vec<f32>, CdrError> {
        let n = self.u32(field)? as usize;
        let bytes = self.take(n.saturating_mul(4), field)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }

    pub fn bytes_seq(&mut self, field: &'static str) -> Result<Vec<u8>, CdrError> {
        let n = self.u32(field)? as usize;
        Ok(self.take(n, field)?.to_vec())
    }

    /// Succeeds when at most alignment padding (< 8 bytes of zeros) is left: rmw pads messages
    /// to a multiple of 4 and records the count in the header's options.
    pub fn finish(self) -> Result<(), CdrError> {
        let rest = &self.data[self.pos..];
        if rest.len() < 8 && rest.iter().all(|&b| b == 0) {
            Ok(())
        } else {
            Err(CdrError::TrailingBytes(rest.len()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.u16(3);
        w.u32(9);
        let buf = w.finish();
        // header, u8, 7 bytes of padding, f64, u16, 2 bytes of padding, u32
        assert_eq!(buf.len(), 4 + 1 + 7 + 8 + 2 + 2 + 4);
        assert_eq!(&buf[..4], &CDR_LE_HEADER);
        assert_eq!(buf[4], 7);
        assert_eq!(&buf[5..12], &[0; 7]);
        assert_eq!(&buf[12..20], &1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.u16("c").unwrap(), 3);
        assert_eq!(r.u32("d").unwrap(), 9);
        r.finish().unwrap();
    }

    #[test]
    fn strings_carry_their_nul_in_the_length() {
        let mut w = CdrWriter::new();
        w.string("map");
        assert_eq!(w.finish(), [0, 1, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]);
    }

    #[test]
    fn bad_input_is_an_error_naming_the_field() {
        assert_eq!(CdrReader::new(&[0, 1]).unwrap_err(), CdrError::NoHeader(2));
        assert!(matches!(
            CdrReader::new(&[0, 0, 0, 0]).unwrap_err(),
            CdrError::Encapsulation(_)
        ));
        let buf = [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, b'x'];
        let err = CdrReader::new(&buf)
            .unwrap()
            .string("frame_id")
            .unwrap_err();
        assert!(err.to_string().contains("frame_id"), "{err}");
        let buf = [0, 1, 0, 0, 2];
        let err = CdrReader::new(&buf).unwrap().bool("decided").unwrap_err();
        assert_eq!(
            err,
            CdrError::Bool {
                field: "decided",
                value: 2
            }
        );
    }
}
