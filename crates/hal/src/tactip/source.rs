//! Frame sources: PNG frame sequences on disk and frames held in memory. The OpenCV camera
//! (feature `opencv`) implements the same trait in [`crate::camera`].

use super::GrayFrame;
use crate::HalError;
use std::path::{Path, PathBuf};

/// Something that yields camera frames one after another.
pub trait FrameSource {
    /// A short name for messages, e.g. the directory or device.
    fn name(&self) -> &str;
    /// The next frame, or `None` when a finite source is exhausted.
    fn next_frame(&mut self) -> Result<Option<GrayFrame>, HalError>;
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn next_frame(&mut self) -> Result<Option<GrayFrame>, HalError> {
        (**self).next_frame()
    }
}

/// The `*.png` files of a directory, in natural order of their names (`f2.png` before
/// `f10.png`), read one by one.
#[derive(Debug, Clone)]
pub struct PngSequence {
    name: String,
    files: Vec<PathBuf>,
    next: usize,
}

impl PngSequence {
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, HalError> {
        let dir = dir.as_ref();
        let entries = std::fs::read_dir(dir).map_err(|e| HalError::io(dir, e))?;
        let mut files = Vec::new();
        for entry in entries {
            let path = entry.map_err(|e| HalError::io(dir, e))?.path();
            if path.is_file()
                && path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("png"))
            {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(HalError::Image {
                path: dir.display().to_string(),
                reason: "no .png frames in this directory".into(),
            });
        }
        files.sort_by(|a, b| {
            natural_cmp(
                &a.file_name().unwrap_or_default().to_string_lossy(),
                &b.file_name().unwrap_or_default().to_string_lossy(),
            )
        });
        Ok(Self {
            name: dir.display().to_string(),
            files,
            next: 0,
        })
    }

    /// The frame files in reading order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for PngSequence {
    fn name(&self) -> &str {
        &self.name
    }
    fn next_frame(&mut self) -> Result<Option<GrayFrame>, HalError> {
        let Some(path) = self.files.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        GrayFrame::load_png(path).map(Some)
    }
}

/// Frames held in memory (rendered frames, tests), optionally repeated forever.
#[derive(Debug, Clone)]
pub struct MemorySource {
    frames: Vec<GrayFrame>,
    next: usize,
    cycle: bool,
}

impl MemorySource {
    pub fn new(frames: Vec<GrayFrame>) -> Self {
        Self {
            frames,
            next: 0,
            cycle: false,
        }
    }

    /// Starts over at the first frame after the last one instead of ending.
    pub fn cycled(mut self) -> Self {
        self.cycle = true;
        self
    }
}

impl FrameSource for MemorySource {
    fn name(&self) -> &str {
        "memory"
    }
    fn next_frame(&mut self) -> Result<Option<GrayFrame>, HalError> {
        if self.next >= self.frames.len() {
            if !self.cycle || self.frames.is_empty() {
                return Ok(None);
            }
            self.next = 0;
        }
        self.next += 1;
        Ok(Some(self.frames[self.next - 1].clone()))
    }
}

/// Compares names so that runs of digits compare by value.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let (mut ai, mut bi) = (a.chars().peekable(), b.chars().peekable());
    loop {
        match (ai.peek().copied(), bi.peek().copied()) {
            (None, None) => return std::cmp::Ordering::Equal,
            (None, Some(_)) => return std::cmp::Ordering::Less,
            (Some(_), None) => return std::cmp::Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let mut na = String::new();
                while let Some(c) = ai.peek().copied().filter(char::is_ascii_digit) {
                    na.push(c);
                    ai.next();
                }
                let mut nb = String::new();
                while let Some(c) = bi.peek().copied().filter(char::is_ascii_digit) {
                    nb.push(c);
                    bi.next();
                }
                let (ta, tb) = (na.trim_start_matches('0'), nb.trim_start_matches('0'));
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then(ta.cmp(tb))
                    .then(na.len().cmp(&nb.len()));
                if ord != std::cmp::Ordering::Equal {
                    return ord;
                }
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(&y);
                }
                ai.next();
                bi.next();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_sorts_numbers_by_value() {
        let mut v = vec!["f10.png", "f2.png", "f1.png", "g.png", "f02.png"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, vec!["f1.png", "f2.png", "f02.png", "f10.png", "g.png"]);
    }

    #[test]
    fn png_sequence_reads_in_order_and_ends() {
        let dir = tempfile::tempdir().unwrap();
        for (i, level) in [(10, 100u8), (2, 20), (1, 10)] {
            GrayFrame::filled(4, 4, level)
                .unwrap()
                .save_png(dir.path().join(format!("frame{i}.png")))
                .unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
        let mut seq = PngSequence::open(dir.path()).unwrap();
        assert_eq!(seq.len(), 3);
        let levels: Vec<u8> = std::iter::from_fn(|| seq.next_frame().unwrap())
            .map(|f| f.pixels()[0])
            .collect();
        assert_eq!(levels, vec![10, 20, 100]);
        let empty = tempfile::tempdir().unwrap();
        assert!(PngSequence::open(empty.path()).is_err());
    }
}
