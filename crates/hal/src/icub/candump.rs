//! Recorded CAN traffic in the candump log format (`candump -l`), one frame per line:
//! `(1436509052.249713) can0 4E0#40F5F5F5F5F5F5F5`. Remote frames are `id#R` (optionally with a
//! length digit), extended ids have 8 hex digits. CAN FD lines (`id##…`) are not supported.

use super::{CanFrame, CanTransport, Recv, TimedFrame};
use crate::HalError;
use std::path::Path;
use std::time::Duration;

/// One parsed log line.
#[derive(Debug, Clone, PartialEq)]
pub struct CandumpLine {
    pub timestamp_s: f64,
    pub interface: String,
    pub frame: CanFrame,
}

/// Parses one candump log line; the error says what is wrong (no line number).
pub fn parse_line(line: &str) -> Result<CandumpLine, String> {
    let line = line.trim();
    let rest = line
        .strip_prefix('(')
        .ok_or("expected `(timestamp)` at the start")?;
    let (ts, rest) = rest.split_once(')').ok_or("unterminated `(timestamp`")?;
    let timestamp_s: f64 = ts
        .trim()
        .parse()
        .map_err(|_| format!("timestamp `{ts}` is not a number"))?;
    if !timestamp_s.is_finite() {
        return Err(format!("timestamp `{ts}` is not finite"));
    }
    let mut fields = rest.split_whitespace();
    let interface = fields.next().ok_or("missing interface name")?.to_string();
    let body = fields.next().ok_or("missing `id#data`")?;
    if let Some(extra) = fields.next() {
        // candump -l may append a direction flag (R/T) after the frame; anything else is wrong.
        if !matches!(extra, "R" | "T") || fields.next().is_some() {
            return Err(format!("unexpected text `{extra}` after the frame"));
        }
    }
    let (id_text, data_text) = body.split_once('#').ok_or("missing `#` in `id#data`")?;
    if data_text.starts_with('#') {
        return Err("CAN FD frames (`##`) are not supported".into());
    }
    if id_text.is_empty() || !id_text.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!("CAN id `{id_text}` is not hexadecimal"));
    }
    let id =
        u32::from_str_radix(id_text, 16).map_err(|_| format!("CAN id `{id_text}` is too large"))?;
    let extended = match id_text.len() {
        1..=3 => false,
        8 => true,
        n => {
            return Err(format!(
                "CAN id `{id_text}` has {n} digits (3 standard, 8 extended)"
            ))
        }
    };
    if !extended && id > 0x7FF {
        return Err(format!("standard CAN id 0x{id:X} exceeds 0x7FF"));
    }
    if extended && id > 0x1FFF_FFFF {
        return Err(format!("extended CAN id 0x{id:X} exceeds 29 bits"));
    }
    let frame = if let Some(r) = data_text.strip_prefix(['R', 'r']) {
        let dlc = match r {
            "" => 0,
            d if d.len() == 1 && d.as_bytes()[0].is_ascii_digit() => d.parse::<u8>().unwrap_or(9),
            _ => return Err(format!("bad remote frame length `{r}`")),
        };
        CanFrame::new_remote(id, extended, dlc).ok_or(format!("remote length {dlc} exceeds 8"))?
    } else {
        let hex: String = data_text.chars().filter(|&c| c != '.').collect();
        if !hex.len().is_multiple_of(2) || !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(format!("data `{data_text}` is not whole hex bytes"));
        }
        if hex.len() > 16 {
            return Err(format!(
                "{} data bytes exceed the 8 of classic CAN",
                hex.len() / 2
            ));
        }
        let bytes: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap_or(0))
            .collect();
        if extended {
            CanFrame::new_extended(id, &bytes)
        } else {
            CanFrame::new(id, &bytes)
        }
        .ok_or("frame out of range")?
    };
    Ok(CandumpLine {
        timestamp_s,
        interface,
        frame,
    })
}

/// Formats a frame as a candump log line (the inverse of [`parse_line`]).
pub fn format_line(timestamp_s: f64, interface: &str, frame: &CanFrame) -> String {
    let id = if frame.is_extended() {
        format!("{:08X}", frame.id())
    } else {
        format!("{:03X}", frame.id())
    };
    let data: String = if frame.is_remote() {
        if frame.dlc() > 0 {
            format!("R{}", frame.dlc())
        } else {
            "R".into()
        }
    } else {
        frame.data().iter().map(|b| format!("{b:02X}")).collect()
    };
    format!("({timestamp_s:.6}) {interface} {id}#{data}")
}

/// A recorded log replayed as a [`CanTransport`]: frames come back in file order, corrupt
/// lines are skipped and counted (with the first few errors kept for the report).
#[derive(Debug)]
pub struct CandumpReplay {
    name: String,
    lines: Vec<CandumpLine>,
    next: usize,
    errors: Vec<HalError>,
    corrupt_lines: usize,
    interface_filter: Option<String>,
}

impl CandumpReplay {
    /// Keeps up to this many parse errors for messages; all are counted.
    pub const MAX_KEPT_ERRORS: usize = 20;

    pub fn open(path: impl AsRef<Path>) -> Result<Self, HalError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| HalError::io(path, e))?;
        Ok(Self::from_text(&path.display().to_string(), &text))
    }

    /// Parses a whole log; blank lines and `#` comments are ignored.
    pub fn from_text(name: &str, text: &str) -> Self {
        let mut lines = Vec::new();
        let mut errors = Vec::new();
        let mut corrupt_lines = 0;
        for (i, line) in text.lines().enumerate() {
            let trimmed = line.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            match parse_line(trimmed) {
                Ok(l) => lines.push(l),
                Err(reason) => {
                    corrupt_lines += 1;
                    if errors.len() < Self::MAX_KEPT_ERRORS {
                        errors.push(HalError::Candump {
                            path: name.to_string(),
                            line: i + 1,
                            reason,
                        });
                    }
                }
            }
        }
        Self {
            name: name.to_string(),
            lines,
            next: 0,
            errors,
            corrupt_lines,
            interface_filter: None,
        }
    }

    /// Replays only frames recorded on this interface.
    pub fn with_interface(mut self, interface: &str) -> Self {
        self.interface_filter = Some(interface.to_string());
        self
    }

    /// Number of lines that could not be parsed.
    pub fn corrupt_lines(&self) -> usize {
        self.corrupt_lines
    }

    /// The first parse errors (up to [`Self::MAX_KEPT_ERRORS`]), with line numbers.
    pub fn errors(&self) -> &[HalError] {
        &self.errors
    }

    /// Frames parsed (before any interface filter).
    pub fn n_frames(&self) -> usize {
        self.lines.len()
    }

    pub fn rewind(&mut self) {
        self.next = 0;
    }
}

impl CanTransport for CandumpReplay {
    fn name(&self) -> &str {
        &self.name
    }

    fn recv(&mut self, _timeout: Duration) -> Result<Recv, HalError> {
        while let Some(l) = self.lines.get(self.next) {
            self.next += 1;
            if self
                .interface_filter
                .as_ref()
                .is_some_and(|f| f != &l.interface)
            {
                continue;
            }
            return Ok(Recv::Frame(TimedFrame {
                timestamp_s: Some(l.timestamp_s),
                frame: l.frame,
            }));
        }
        Ok(Recv::Closed)
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), HalError> {
        Err(HalError::Can {
            id: frame.id(),
            reason: format!("{}: a recorded log cannot send frames", self.name),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_standard_extended_remote_and_roundtrips() {
        let l = parse_line("(1436509052.249713) can0 4E0#40F5F5F5F5F5F5F5").unwrap();
        assert_eq!(l.interface, "can0");
        assert!((l.timestamp_s - 1436509052.249713).abs() < 1e-6);
        assert_eq!(l.frame.id(), 0x4E0);
        assert_eq!(
            l.frame.data(),
            &[0x40, 0xF5, 0xF5, 0xF5, 0xF5, 0xF5, 0xF5, 0xF5]
        );
        assert_eq!(
            format_line(l.timestamp_s, "can0", &l.frame),
            "(1436509052.249713) can0 4E0#40F5F5F5F5F5F5F5"
        );
        let e = parse_line("(1.0) vcan0 12345678#0102 R").unwrap();
        assert!(e.frame.is_extended());
        assert_eq!(e.frame.data(), &[1, 2]);
        let r = parse_line("(1.0) vcan0 123#R").unwrap();
        assert!(r.frame.is_remote());
        let empty = parse_line("(2.5) can1 7FF#").unwrap();
        assert_eq!(empty.frame.dlc(), 0);
        let dotted = parse_line("(2.5) can1 100#01.02.03").unwrap();
        assert_eq!(dotted.frame.data(), &[1, 2, 3]);
    }

    #[test]
    fn corrupt_lines_are_refused_with_a_reason() {
        for (line, needle) in [
            ("1.0 can0 4E0#40", "timestamp"),
            ("(abc) can0 4E0#40", "not a number"),
            ("(1.0) can0", "missing"),
            ("(1.0) can0 4E0-40", "#"),
            ("(1.0) can0 XYZ#40", "hexadecimal"),
            ("(1.0) can0 800#40", "0x7FF"),
            ("(1.0) can0 4E0#4", "whole hex bytes"),
            ("(1.0) can0 4E0#000102030405060708", "exceed"),
            ("(1.0) can0 4E0##1", "FD"),
            ("(1.0) can0 12345#00", "digits"),
            ("(1.0) can0 4E0#00 junk", "unexpected"),
        ] {
            let err = parse_line(line).unwrap_err();
            assert!(err.contains(needle), "{line}: {err}");
        }
    }

    #[test]
    fn replay_counts_corrupt_lines_and_filters_interfaces() {
        let text = "# comment\n(1.0) can0 4E0#40F5F5F5F5F5F5F5\ngarbage\n\n(1.1) can1 4E0#40\n(1.2) can0 4E0#C0F5F5F5F5F50000\n";
        let mut replay = CandumpReplay::from_text("log", text).with_interface("can0");
        assert_eq!(replay.corrupt_lines(), 1);
        let msg = replay.errors()[0].to_string();
        assert!(msg.starts_with("log:3:"), "{msg}");
        let mut ids = Vec::new();
        while let Recv::Frame(f) = replay.recv(Duration::ZERO).unwrap() {
            ids.push((f.timestamp_s.unwrap(), f.frame.data()[0]));
        }
        assert_eq!(ids, vec![(1.0, 0x40), (1.2, 0xC0)]);
        assert!(replay.send(&CanFrame::new(1, &[]).unwrap()).is_err());
    }
}
