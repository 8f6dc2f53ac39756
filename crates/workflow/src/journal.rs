//! The collection journal: an append-only file of taps, synced tap by tap, that survives a crash
//! or Ctrl-C at any byte and resumes with nothing lost or doubled.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! header : b"ATJOURN1" | u32 json_len | json (JournalHeader) | u32 crc32(json)
//! record : b"TAPR" | u64 index | u32 location | u32 identity | f32 × (n_samples·n_dims) | u32 crc32(index..values)
//! ```
//!
//! Records are fixed-size for a journal, so a torn write can only leave a short or bad-CRC *last*
//! record; opening the journal truncates it away. A bad record anywhere else is corruption and is
//! reported, never skipped.

use activetouch_perception::Tap;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"ATJOURN1";
const RECORD_MAGIC: &[u8; 4] = b"TAPR";

/// What a journal holds; a resumed collection must agree with it exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JournalHeader {
    pub n_samples: usize,
    pub n_dims: usize,
    /// Number of taps the collection plans to record.
    pub planned_taps: u64,
    /// Fingerprint of the resolved setup, so a journal is never resumed with another setup.
    pub setup_fingerprint: String,
}

/// What differs between the journal on disk and this run, in the setup's words.
fn header_difference(existing: &JournalHeader, run: &JournalHeader) -> String {
    let mut differences = Vec::new();
    if (existing.n_samples, existing.n_dims) != (run.n_samples, run.n_dims) {
        differences.push(format!(
            "taps of {} samples × {} dims on disk, {} × {} in this run",
            existing.n_samples, existing.n_dims, run.n_samples, run.n_dims
        ));
    }
    if existing.planned_taps != run.planned_taps {
        differences.push(format!(
            "{} planned taps on disk, {} in this run",
            existing.planned_taps, run.planned_taps
        ));
    }
    if existing.setup_fingerprint != run.setup_fingerprint {
        differences.push("the setup's robot, sensor, grid or tap settings changed".into());
    }
    differences.join("; ")
}

/// One recorded tap with its class labels.
#[derive(Debug, Clone, PartialEq)]
pub struct JournalRecord {
    pub index: u64,
    pub location: u32,
    pub identity: u32,
    pub tap: Tap,
}

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a collection journal (it does not begin with the journal signature ATJOURN1); move the file away or collect into a new output directory")]
    NotAJournal { path: PathBuf },
    #[error("{path}: corrupt collection journal: {reason}; move the file away or collect into a new output directory")]
    Corrupt { path: PathBuf, reason: String },
    #[error("{path}: the journal was written by a different setup ({reason}); use a new output directory or the original setup")]
    Mismatch { path: PathBuf, reason: String },
    #[error("tap {index} has {got_samples} × {got_dims} values, the journal expects {n_samples} × {n_dims}")]
    WrongShape {
        index: u64,
        got_samples: usize,
        got_dims: usize,
        n_samples: usize,
        n_dims: usize,
    },
    #[error("tap index {got} appended out of order; the journal expects {expected}")]
    OutOfOrder { got: u64, expected: u64 },
}

/// An open journal positioned for appending.
pub struct Journal {
    path: PathBuf,
    file: File,
    header: JournalHeader,
    next_index: u64,
}

impl Journal {
    /// Opens the journal at `path`, creating it with `header` if absent. An existing journal must
    /// have the same header; a torn last record is truncated. Returns the journal and the records
    /// already in it, in order.
    pub fn open_or_create(
        path: &Path,
        header: &JournalHeader,
    ) -> Result<(Self, Vec<JournalRecord>), JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        if !path.exists() {
            let mut file = OpenOptions::new()
                .create_new(true)
                .read(true)
                .write(true)
                .open(path)
                .map_err(io)?;
            let json = serde_json::to_vec(header).expect("header serialises");
            let mut bytes = Vec::with_capacity(json.len() + 16);
            bytes.extend_from_slice(MAGIC);
            bytes.extend_from_slice(&(json.len() as u32).to_le_bytes());
            bytes.extend_from_slice(&json);
            bytes.extend_from_slice(&crc32(&json).to_le_bytes());
            file.write_all(&bytes).map_err(io)?;
            file.sync_all().map_err(io)?;
            sync_parent(path);
            return Ok((
                Self {
                    path: path.to_path_buf(),
                    file,
                    header: header.clone(),
                    next_index: 0,
                },
                Vec::new(),
            ));
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io)?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io)?;
        let (existing, records_start) = parse_header(path, &bytes)?;
        if existing != *header {
            return Err(JournalError::Mismatch {
                path: path.to_path_buf(),
                reason: header_difference(&existing, header),
            });
        }
        let (records, offset) = parse_records(path, &bytes, records_start, header)?;
        if offset != bytes.len() {
            file.set_len(offset as u64).map_err(io)?;
            file.sync_all().map_err(io)?;
        }
        file.seek(SeekFrom::End(0)).map_err(io)?;
        let next_index = records.len() as u64;
        Ok((
            Self {
                path: path.to_path_buf(),
                file,
                header: header.clone(),
                next_index,
            },
            records,
        ))
    }

    pub fn header(&self) -> &JournalHeader {
        &self.header
    }

    /// Index the next appended tap must have.
    pub fn next_index(&self) -> u64 {
        self.next_index
    }

    /// Appends one tap and syncs it to disk before returning.
    pub fn append(&mut self, record: &JournalRecord) -> Result<(), JournalError> {
        if record.index != self.next_index {
            return Err(JournalError::OutOfOrder {
                got: record.index,
                expected: self.next_index,
            });
        }
        let tap = &record.tap;
        if tap.n_samples() != self.header.n_samples || tap.n_dims() != self.header.n_dims {
            return Err(JournalError::WrongShape {
                index: record.index,
                got_samples: tap.n_samples(),
                got_dims: tap.n_dims(),
                n_samples: self.header.n_samples,
                n_dims: self.header.n_dims,
            });
        }
        let mut bytes = Vec::with_capacity(record_len(&self.header).unwrap_or(0));
        bytes.extend_from_slice(RECORD_MAGIC);
        let body_start = bytes.len();
        bytes.extend_from_slice(&record.index.to_le_bytes());
        bytes.extend_from_slice(&record.location.to_le_bytes());
        bytes.extend_from_slice(&record.identity.to_le_bytes());
        for v in tap.values() {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let crc = crc32(&bytes[body_start..]);
        bytes.extend_from_slice(&crc.to_le_bytes());
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        self.file.write_all(&bytes).map_err(io)?;
        self.file.sync_data().map_err(io)?;
        self.next_index += 1;
        Ok(())
    }
}

/// `None` when the header's shape does not fit in memory's address range.
fn record_len(header: &JournalHeader) -> Option<usize> {
    header
        .n_samples
        .checked_mul(header.n_dims)?
        .checked_mul(4)?
        .checked_add(4 + 8 + 4 + 4 + 4)
}

/// Reads a whole journal from its bytes as [`Journal::open_or_create`] does, without a file:
/// its header, its records in order, and the length of the valid prefix (a torn last record
/// lies beyond it). `path` names the journal in error messages.
pub fn decode(
    path: &Path,
    bytes: &[u8],
) -> Result<(JournalHeader, Vec<JournalRecord>, usize), JournalError> {
    let (header, records_start) = parse_header(path, bytes)?;
    let (records, valid_len) = parse_records(path, bytes, records_start, &header)?;
    Ok((header, records, valid_len))
}

/// The records from `records_start` on, and where the valid ones end.
fn parse_records(
    path: &Path,
    bytes: &[u8],
    records_start: usize,
    header: &JournalHeader,
) -> Result<(Vec<JournalRecord>, usize), JournalError> {
    let record_len = record_len(header).ok_or_else(|| JournalError::Corrupt {
        path: path.to_path_buf(),
        reason: "header declares a tap shape too large to store".into(),
    })?;
    let mut records = Vec::new();
    let mut offset = records_start;
    while offset < bytes.len() {
        let remaining = bytes.len() - offset;
        let is_last_slot = remaining <= record_len;
        let parsed = if remaining < record_len {
            None
        } else {
            parse_record(&bytes[offset..offset + record_len], header)
        };
        match parsed {
            Some(record) if record.index == records.len() as u64 => {
                records.push(record);
                offset += record_len;
            }
            Some(record) => {
                return Err(JournalError::Corrupt {
                    path: path.to_path_buf(),
                    reason: format!(
                        "record at byte {offset} has index {}, expected {}",
                        record.index,
                        records.len()
                    ),
                })
            }
            None if is_last_slot => break, // torn write at the tail: drop it below
            None => {
                return Err(JournalError::Corrupt {
                    path: path.to_path_buf(),
                    reason: format!("bad record at byte {offset} followed by more data"),
                })
            }
        }
    }
    Ok((records, offset))
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<(JournalHeader, usize), JournalError> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(JournalError::NotAJournal {
            path: path.to_path_buf(),
        });
    }
    let corrupt = |reason: &str| JournalError::Corrupt {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    };
    let len_bytes: [u8; 4] = bytes
        .get(8..12)
        .ok_or_else(|| corrupt("header cut short"))?
        .try_into()
        .expect("4 bytes");
    let json_len = u32::from_le_bytes(len_bytes) as usize;
    let json = bytes
        .get(12..12 + json_len)
        .ok_or_else(|| corrupt("header cut short"))?;
    let crc_bytes: [u8; 4] = bytes
        .get(12 + json_len..16 + json_len)
        .ok_or_else(|| corrupt("header cut short"))?
        .try_into()
        .expect("4 bytes");
    if u32::from_le_bytes(crc_bytes) != crc32(json) {
        return Err(corrupt("header checksum mismatch"));
    }
    let header: JournalHeader = serde_json::from_slice(json)
        .map_err(|e| corrupt(&format!("header is not valid JSON: {e}")))?;
    if header.n_samples == 0 || header.n_dims == 0 {
        return Err(corrupt("header declares an empty tap shape"));
    }
    Ok((header, 16 + json_len))
}

fn parse_record(bytes: &[u8], header: &JournalHeader) -> Option<JournalRecord> {
    if &bytes[..4] != RECORD_MAGIC {
        return None;
    }
    let body = &bytes[4..bytes.len() - 4];
    let crc = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().ok()?);
    if crc != crc32(body) {
        return None;
    }
    let index = u64::from_le_bytes(body[0..8].try_into().ok()?);
    let location = u32::from_le_bytes(body[8..12].try_into().ok()?);
    let identity = u32::from_le_bytes(body[12..16].try_into().ok()?);
    let values: Vec<f32> = body[16..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    let tap = Tap::new(header.n_samples, header.n_dims, values).ok()?;
    Some(JournalRecord {
        index,
        location,
        identity,
        tap,
    })
}

/// Makes a newly created file's directory entry durable (best effort; not all platforms allow it).
fn sync_parent(path: &Path) {
    if let Some(parent) = path.parent() {
        if let Ok(dir) = File::open(parent) {
            let _ = dir.sync_all();
        }
    }
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as used by zip and PNG.
pub fn crc32(data: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut table = [0u32; 256];
        for (i, entry) in table.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *entry = c;
        }
        table
    });
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc = table[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    crc ^ 0xFFFF_FFFF
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> JournalHeader {
        JournalHeader {
            n_samples: 3,
            n_dims: 2,
            planned_taps: 10,
            setup_fingerprint: "abc".into(),
        }
    }

    fn record(index: u64) -> JournalRecord {
        let values = (0..6).map(|v| v as f32 + index as f32 * 10.0).collect();
        JournalRecord {
            index,
            location: index as u32 % 3,
            identity: 1,
            tap: Tap::new(3, 2, values).unwrap(),
        }
    }

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn records_survive_reopen_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        let (mut journal, existing) = Journal::open_or_create(&path, &header()).unwrap();
        assert!(existing.is_empty());
        for i in 0..4 {
            journal.append(&record(i)).unwrap();
        }
        drop(journal);
        let (journal, existing) = Journal::open_or_create(&path, &header()).unwrap();
        assert_eq!(existing, (0..4).map(record).collect::<Vec<_>>());
        assert_eq!(journal.next_index(), 4);
    }

    #[test]
    fn a_torn_last_record_is_dropped_at_every_cut() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        let (mut journal, _) = Journal::open_or_create(&path, &header()).unwrap();
        for i in 0..3 {
            journal.append(&record(i)).unwrap();
        }
        drop(journal);
        let full = std::fs::read(&path).unwrap();
        let rec = record_len(&header()).unwrap();
        for cut in 1..rec {
            std::fs::write(&path, &full[..full.len() - cut]).unwrap();
            let (mut journal, existing) = Journal::open_or_create(&path, &header()).unwrap();
            assert_eq!(existing.len(), 2, "cut {cut}");
            journal.append(&record(2)).unwrap();
            drop(journal);
            assert_eq!(std::fs::read(&path).unwrap(), full, "cut {cut}");
        }
    }

    #[test]
    fn corruption_before_the_tail_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        let (mut journal, _) = Journal::open_or_create(&path, &header()).unwrap();
        for i in 0..3 {
            journal.append(&record(i)).unwrap();
        }
        drop(journal);
        let mut bytes = std::fs::read(&path).unwrap();
        let first_record = bytes.len() - 3 * record_len(&header()).unwrap();
        bytes[first_record + 20] ^= 0xFF;
        std::fs::write(&path, &bytes).unwrap();
        let err = Journal::open_or_create(&path, &header()).err().unwrap();
        assert!(matches!(err, JournalError::Corrupt { .. }), "{err}");
    }

    #[test]
    fn another_setup_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        Journal::open_or_create(&path, &header()).unwrap();
        let mut other = header();
        other.setup_fingerprint = "xyz".into();
        let err = Journal::open_or_create(&path, &other).err().unwrap();
        assert!(matches!(err, JournalError::Mismatch { .. }), "{err}");
        std::fs::write(&path, b"hello").unwrap();
        let err = Journal::open_or_create(&path, &header()).err().unwrap();
        assert!(matches!(err, JournalError::NotAJournal { .. }), "{err}");
    }

    #[test]
    fn out_of_order_and_wrong_shape_appends_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        let (mut journal, _) = Journal::open_or_create(&path, &header()).unwrap();
        assert!(matches!(
            journal.append(&record(1)),
            Err(JournalError::OutOfOrder { .. })
        ));
        let mut bad = record(0);
        bad.tap = Tap::new(2, 2, vec![0.0; 4]).unwrap();
        assert!(matches!(
            journal.append(&bad),
            Err(JournalError::WrongShape { .. })
        ));
    }
}
