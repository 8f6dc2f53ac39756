//! Grayscale frames and PNG input/output.
//!
//! Pixel centres are at integer coordinates: `(0, 0)` is the centre of the top-left pixel, x runs
//! along a row, y down the columns. Every pin position in this crate uses that convention.

use crate::HalError;
use std::path::Path;

/// An 8-bit grayscale frame, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayFrame {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

/// How many decoded bytes one byte of a PNG file can justify: zlib's largest expansion (1032:1)
/// times the largest widening decoding does (a 1-bit palette index with transparency becomes 4
/// bytes of RGBA: 32 ×). The header's size is only the file's claim; a frame larger than its
/// data can hold is refused unallocated.
pub const PNG_MAX_EXPANSION: usize = 1032 * 32;

impl GrayFrame {
    /// Checks that `pixels` fills `width × height` (both at least 1).
    pub fn new(width: usize, height: usize, pixels: Vec<u8>) -> Result<Self, HalError> {
        if width == 0 || height == 0 {
            return Err(HalError::FrameSize(format!(
                "a frame needs at least one pixel, got {width} × {height}"
            )));
        }
        if pixels.len() != width * height {
            return Err(HalError::FrameSize(format!(
                "{} bytes do not fill {width} × {height} pixels",
                pixels.len()
            )));
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }

    /// A frame filled with one gray level.
    pub fn filled(width: usize, height: usize, level: u8) -> Result<Self, HalError> {
        Self::new(width, height, vec![level; width * height])
    }

    /// Converts interleaved 8-bit RGB (ITU-R BT.601 luma, integer arithmetic).
    pub fn from_rgb(width: usize, height: usize, rgb: &[u8]) -> Result<Self, HalError> {
        Self::from_interleaved(width, height, rgb, 3)
    }

    /// Converts interleaved 8-bit pixels with `channels` = 1 (gray), 2 (gray + alpha),
    /// 3 (RGB) or 4 (RGBA); alpha is ignored.
    pub fn from_interleaved(
        width: usize,
        height: usize,
        data: &[u8],
        channels: usize,
    ) -> Result<Self, HalError> {
        if !(1..=4).contains(&channels) {
            return Err(HalError::FrameSize(format!(
                "{channels} channels per pixel are not supported"
            )));
        }
        if data.len() != width * height * channels {
            return Err(HalError::FrameSize(format!(
                "{} bytes do not fill {width} × {height} pixels of {channels} channels",
                data.len()
            )));
        }
        let pixels = match channels {
            1 => data.to_vec(),
            2 => data.chunks_exact(2).map(|p| p[0]).collect(),
            _ => data
                .chunks_exact(channels)
                .map(|p| {
                    ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8
                })
                .collect(),
        };
        Self::new(width, height, pixels)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    pub fn pixels_mut(&mut self) -> &mut [u8] {
        &mut self.pixels
    }

    /// Gray level at column `x`, row `y`, or `None` outside the frame.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        (x < self.width && y < self.height).then(|| self.pixels[y * self.width + x])
    }

    /// Loads a PNG (gray, gray+alpha, RGB, RGBA, palette; 1–16 bit) as 8-bit gray.
    pub fn load_png(path: impl AsRef<Path>) -> Result<Self, HalError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| HalError::io(path, e))?;
        Self::decode_png(&bytes).map_err(|reason| HalError::Image {
            path: path.display().to_string(),
            reason,
        })
    }

    /// Decodes PNG bytes; the error says what is wrong with them. A header whose frame would
    /// take more than [`PNG_MAX_EXPANSION`] × the file's size decoded is refused before anything
    /// is allocated.
    pub fn decode_png(bytes: &[u8]) -> Result<Self, String> {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder
            .read_info()
            .map_err(|e| format!("not a readable PNG: {e}"))?;
        let (width, height) = (reader.info().width, reader.info().height);
        let size = reader
            .output_buffer_size()
            .filter(|&size| size <= bytes.len().saturating_mul(PNG_MAX_EXPANSION))
            .ok_or_else(|| {
                format!(
                    "PNG header claims {width} × {height} pixels, more than its {} bytes of \
                     data can hold; the file is corrupt",
                    bytes.len()
                )
            })?;
        let mut buf = vec![0u8; size];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| format!("corrupt PNG data: {e}"))?;
        let channels = match info.color_type {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Indexed => return Err("palette PNG was not expanded".into()),
        };
        let (w, h) = (info.width as usize, info.height as usize);
        let row_bytes = w * channels;
        // Rows may be padded to `line_size`; keep only the pixels.
        let mut data = Vec::with_capacity(row_bytes * h);
        for row in buf[..info.buffer_size().min(buf.len())]
            .chunks(info.line_size.max(1))
            .take(h)
        {
            data.extend_from_slice(&row[..row_bytes.min(row.len())]);
        }
        Self::from_interleaved(w, h, &data, channels).map_err(|e| e.to_string())
    }

    /// Writes an 8-bit grayscale PNG.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), HalError> {
        let path = path.as_ref();
        let file = std::fs::File::create(path).map_err(|e| HalError::io(path, e))?;
        let mut encoder = png::Encoder::new(
            std::io::BufWriter::new(file),
            self.width as u32,
            self.height as u32,
        );
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        let image_err = |e: png::EncodingError| HalError::Image {
            path: path.display().to_string(),
            reason: format!("cannot write PNG: {e}"),
        };
        let mut writer = encoder.write_header().map_err(image_err)?;
        writer.write_image_data(&self.pixels).map_err(image_err)?;
        writer.finish().map_err(image_err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_to_gray_uses_luma_weights() {
        let f = GrayFrame::from_rgb(3, 1, &[255, 0, 0, 0, 255, 0, 255, 255, 255]).unwrap();
        assert_eq!(f.pixels(), &[77, 149, 255]);
    }

    #[test]
    fn wrong_buffer_sizes_are_refused() {
        assert!(GrayFrame::new(4, 4, vec![0; 15]).is_err());
        assert!(GrayFrame::new(0, 4, vec![]).is_err());
        assert!(GrayFrame::from_rgb(2, 2, &[0; 11]).is_err());
    }

    #[test]
    fn png_roundtrip_and_garbage_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.png");
        let f = GrayFrame::new(5, 3, (0..15).map(|v| v * 10).collect()).unwrap();
        f.save_png(&path).unwrap();
        assert_eq!(GrayFrame::load_png(&path).unwrap(), f);
        std::fs::write(&path, b"not a png").unwrap();
        let err = GrayFrame::load_png(&path).unwrap_err().to_string();
        assert!(err.contains("f.png"), "{err}");
    }
}
