//! File formats for real captures: 16-bit PNG depth frames (mm) and PLY point clouds.
//!
//! - **Depth PNG**: one channel, 16 bits per pixel, the value is the depth in millimetres, `0`
//!   invalid — the format Kinect tools and OpenCV's `imwrite` of a `CV_16U` depth map produce.
//!   8-bit or multi-channel PNGs are refused (they cannot hold millimetres).
//! - **PLY**: reads `ascii` and `binary_little_endian` files with a `vertex` element holding
//!   `x y z` (any numeric type; other properties and elements are skipped). Writes
//!   `binary_little_endian` with `x y z` as `double` and, when given, `nx ny nz curvature` as
//!   `double` (PCL's property names).

use crate::cloud::DepthImage;
use crate::error::{Result, VisionError};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

fn io_err(path: &Path, source: std::io::Error) -> VisionError {
    VisionError::Io {
        path: path.display().to_string(),
        source,
    }
}
fn fmt_err(path: &Path, reason: impl Into<String>) -> VisionError {
    VisionError::Format {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// Reads a 16-bit grayscale PNG of depths in mm (0 = invalid).
pub fn read_depth_png(path: &Path) -> Result<DepthImage> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    decode_depth_png(&bytes, path)
}

/// As [`read_depth_png`], from the bytes of a PNG file; `path` names it in error messages.
pub fn decode_depth_png(bytes: &[u8], path: &Path) -> Result<DepthImage> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| fmt_err(path, format!("not a readable PNG: {e}")))?;
    let info = reader.info();
    let (w, h) = (info.width as usize, info.height as usize);
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(fmt_err(
            path,
            format!(
                "depth PNG must be 16-bit grayscale (mm), found {} at {} bits per sample",
                format!("{:?}", info.color_type).to_lowercase(),
                info.bit_depth as u8
            ),
        ));
    }
    // The header's size is only the file's claim: a frame larger than zlib's largest
    // expansion (1032:1) of the file's bytes is refused before anything is allocated for it.
    const DEFLATE_MAX_EXPANSION: usize = 1032;
    let size = reader
        .output_buffer_size()
        .filter(|&size| size <= bytes.len().saturating_mul(DEFLATE_MAX_EXPANSION))
        .ok_or_else(|| {
            fmt_err(
                path,
                format!(
                    "PNG header claims {w} × {h} pixels, more than its {} bytes of data can \
                     hold; the file is corrupt",
                    bytes.len()
                ),
            )
        })?;
    let mut buf = vec![0u8; size];
    let out = reader
        .next_frame(&mut buf)
        .map_err(|e| fmt_err(path, format!("corrupt PNG data: {e}")))?;
    let bytes = &buf[..out.buffer_size()];
    if bytes.len() != w * h * 2 {
        return Err(fmt_err(path, "PNG data size does not match its header"));
    }
    let depth: Vec<u16> = bytes
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect();
    DepthImage::from_u16_mm(w, h, &depth)
}

/// Writes a depth image as a 16-bit grayscale PNG in mm (invalid → 0).
pub fn write_depth_png(path: &Path, depth: &DepthImage) -> Result<()> {
    write_depth_png_u16(path, depth.width(), depth.height(), &depth.to_u16_mm())
}

/// Writes raw `u16` millimetre depths (row-major) as a 16-bit grayscale PNG.
pub fn write_depth_png_u16(
    path: &Path,
    width: usize,
    height: usize,
    depth_mm: &[u16],
) -> Result<()> {
    if width.checked_mul(height) != Some(depth_mm.len()) || depth_mm.is_empty() {
        return Err(VisionError::BufferLength {
            what: "depth PNG",
            len: depth_mm.len(),
            width,
            height,
        });
    }
    let (wu, hu) = (
        u32::try_from(width).map_err(|_| fmt_err(path, "image too wide"))?,
        u32::try_from(height).map_err(|_| fmt_err(path, "image too tall"))?,
    );
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), wu, hu);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut writer = enc
        .write_header()
        .map_err(|e| fmt_err(path, format!("PNG header: {e}")))?;
    let bytes: Vec<u8> = depth_mm.iter().flat_map(|d| d.to_be_bytes()).collect();
    writer
        .write_image_data(&bytes)
        .map_err(|e| fmt_err(path, format!("PNG data: {e}")))?;
    writer
        .finish()
        .map_err(|e| fmt_err(path, format!("PNG finish: {e}")))
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PlyType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl PlyType {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn read_le(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar(String, PlyType),
    List(PlyType, PlyType),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

/// Reads the vertex positions `x y z` of a PLY file (ascii or binary little-endian).
pub fn read_ply_points(path: &Path) -> Result<Vec<[f64; 3]>> {
    let file = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    read_ply_points_from(BufReader::new(file), path)
}

/// As [`read_ply_points`], from the bytes of a PLY file; `path` names it in error messages.
pub fn decode_ply_points(bytes: &[u8], path: &Path) -> Result<Vec<[f64; 3]>> {
    read_ply_points_from(bytes, path)
}

fn read_ply_points_from<R: BufRead>(mut r: R, path: &Path) -> Result<Vec<[f64; 3]>> {
    let mut line = String::new();
    let next_line = |r: &mut R, line: &mut String| -> Result<()> {
        line.clear();
        let mut bytes = Vec::new();
        let n = r
            .read_until(b'\n', &mut bytes)
            .map_err(|e| io_err(path, e))?;
        if n == 0 {
            return Err(fmt_err(path, "PLY header ends before `end_header`"));
        }
        *line = String::from_utf8(bytes)
            .map_err(|_| fmt_err(path, "not a PLY file (its header is not text)"))?;
        Ok(())
    };
    next_line(&mut r, &mut line)?;
    if line.trim_end() != "ply" {
        return Err(fmt_err(path, "not a PLY file (no `ply` magic line)"));
    }
    let mut ascii = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        next_line(&mut r, &mut line)?;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", "ascii", _] => ascii = Some(true),
            ["format", "binary_little_endian", _] => ascii = Some(false),
            ["format", f, ..] => {
                return Err(fmt_err(
                    path,
                    format!("unsupported PLY format `{f}` (ascii or binary_little_endian)"),
                ))
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| fmt_err(path, format!("bad element count `{count}`")))?,
                props: Vec::new(),
            }),
            ["property", "list", ct, it, _name] => {
                let (c, i) = (PlyType::parse(ct), PlyType::parse(it));
                let el = elements
                    .last_mut()
                    .ok_or_else(|| fmt_err(path, "property before any element"))?;
                match (c, i) {
                    (Some(c), Some(i)) => el.props.push(Property::List(c, i)),
                    _ => return Err(fmt_err(path, format!("unknown list types `{ct} {it}`"))),
                }
            }
            ["property", ty, name] => {
                let t = PlyType::parse(ty)
                    .ok_or_else(|| fmt_err(path, format!("unknown property type `{ty}`")))?;
                elements
                    .last_mut()
                    .ok_or_else(|| fmt_err(path, "property before any element"))?
                    .props
                    .push(Property::Scalar(name.to_string(), t));
            }
            ["end_header"] => break,
            other => {
                return Err(fmt_err(
                    path,
                    format!("unexpected header line `{}`", other.join(" ")),
                ))
            }
        }
    }
    let ascii = ascii.ok_or_else(|| fmt_err(path, "PLY header has no `format` line"))?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| fmt_err(path, "PLY has no `vertex` element"))?;
    let col = |n: &str| {
        elements[vi]
            .props
            .iter()
            .position(|p| matches!(p, Property::Scalar(name, _) if name == n))
            .ok_or_else(|| fmt_err(path, format!("vertex element has no scalar property `{n}`")))
    };
    let (cx, cy, cz) = (col("x")?, col("y")?, col("z")?);
    // The count is the file's claim: reserve a little, grow with what is really read.
    let mut points = Vec::with_capacity(elements[vi].count.min(1 << 16));
    if ascii {
        let mut text = String::new();
        r.read_to_string(&mut text).map_err(|e| io_err(path, e))?;
        let mut tokens = text.split_whitespace();
        let mut take = |what: &str| -> Result<f64> {
            let t = tokens
                .next()
                .ok_or_else(|| fmt_err(path, format!("file ends inside {what}")))?;
            t.parse::<f64>()
                .map_err(|_| fmt_err(path, format!("bad number `{t}` in {what}")))
        };
        for (ei, el) in elements.iter().enumerate() {
            // an element without properties holds no data, whatever its count claims
            let count = if el.props.is_empty() { 0 } else { el.count };
            for _ in 0..count {
                let mut vals = Vec::new();
                for p in &el.props {
                    match p {
                        Property::Scalar(..) => vals.push(take(&el.name)?),
                        Property::List(..) => {
                            let n = take(&el.name)?;
                            if !(n >= 0.0 && n.fract() == 0.0 && n < 1e6) {
                                return Err(fmt_err(path, format!("bad list length {n}")));
                            }
                            for _ in 0..n as usize {
                                take(&el.name)?;
                            }
                            vals.push(f64::NAN);
                        }
                    }
                }
                if ei == vi {
                    points.push([vals[cx], vals[cy], vals[cz]]);
                }
            }
            if ei == vi {
                break;
            }
        }
    } else {
        for (ei, el) in elements.iter().enumerate() {
            let count = if el.props.is_empty() { 0 } else { el.count };
            for _ in 0..count {
                let mut xyz = [0.0; 3];
                for (pi, p) in el.props.iter().enumerate() {
                    match p {
                        Property::Scalar(_, t) => {
                            let mut b = [0u8; 8];
                            r.read_exact(&mut b[..t.size()]).map_err(|_| {
                                fmt_err(path, format!("file ends inside element `{}`", el.name))
                            })?;
                            let v = t.read_le(&b);
                            if ei == vi {
                                if pi == cx {
                                    xyz[0] = v;
                                } else if pi == cy {
                                    xyz[1] = v;
                                } else if pi == cz {
                                    xyz[2] = v;
                                }
                            }
                        }
                        Property::List(ct, it) => {
                            let mut b = [0u8; 8];
                            r.read_exact(&mut b[..ct.size()])
                                .map_err(|_| fmt_err(path, "file ends inside a list"))?;
                            let n = ct.read_le(&b);
                            if !(0.0..1e6).contains(&n) {
                                return Err(fmt_err(path, format!("bad list length {n}")));
                            }
                            let want = (n as usize * it.size()) as u64;
                            let skipped =
                                std::io::copy(&mut (&mut r).take(want), &mut std::io::sink())
                                    .map_err(|e| io_err(path, e))?;
                            if skipped != want {
                                return Err(fmt_err(path, "file ends inside a list"));
                            }
                        }
                    }
                }
                if ei == vi {
                    points.push(xyz);
                }
            }
            if ei == vi {
                break;
            }
        }
    }
    Ok(points)
}

/// Writes points (and optionally per-point normals and curvature) as binary little-endian PLY.
/// Non-finite points are skipped (with their normals).
pub fn write_ply(
    path: &Path,
    points: &[[f64; 3]],
    normals_curvature: Option<(&[[f64; 3]], &[f64])>,
) -> Result<()> {
    if let Some((n, c)) = normals_curvature {
        if n.len() != points.len() || c.len() != points.len() {
            return Err(VisionError::Parameter {
                name: "normals_curvature",
                reason: format!(
                    "{} normals / {} curvatures for {} points",
                    n.len(),
                    c.len(),
                    points.len()
                ),
            });
        }
    }
    let keep: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].iter().all(|v| v.is_finite()))
        .collect();
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment activetouch-vision, mm\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\n",
        keep.len()
    );
    if normals_curvature.is_some() {
        header.push_str("property double nx\nproperty double ny\nproperty double nz\nproperty double curvature\n");
    }
    header.push_str("end_header\n");
    let mut bytes = header.into_bytes();
    for &i in &keep {
        for v in points[i] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        if let Some((n, c)) = normals_curvature {
            for v in n[i] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.extend_from_slice(&c[i].to_le_bytes());
        }
    }
    w.write_all(&bytes).map_err(|e| io_err(path, e))?;
    w.flush().map_err(|e| io_err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("activetouch-vision-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn depth_png_round_trip_and_8bit_refused() {
        let p = tmp("d.png");
        let d = DepthImage::from_u16_mm(3, 2, &[0, 1, 65535, 1000, 1234, 0]).unwrap();
        write_depth_png(&p, &d).unwrap();
        let back = read_depth_png(&p).unwrap();
        assert_eq!(back.to_u16_mm(), vec![0, 1, 65535, 1000, 1234, 0]);
        // 8-bit image
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = png::Encoder::new(f, 2, 1);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header()
            .unwrap()
            .write_image_data(&[1, 2])
            .unwrap();
        assert!(matches!(
            read_depth_png(&p),
            Err(VisionError::Format { .. })
        ));
        std::fs::write(&p, b"not a png").unwrap();
        assert!(read_depth_png(&p).is_err());
        assert!(read_depth_png(&tmp("missing.png")).is_err());
    }

    #[test]
    fn ply_binary_round_trip_and_ascii_read() {
        let p = tmp("c.ply");
        let pts = [[1.0, 2.0, 3.0], [f64::NAN; 3], [-4.5, 0.25, 1e3]];
        let n = [[0.0, 0.0, 1.0]; 3];
        write_ply(&p, &pts, Some((&n, &[0.1, 0.2, 0.3]))).unwrap();
        let back = read_ply_points(&p).unwrap();
        assert_eq!(back, vec![pts[0], pts[2]]);
        std::fs::write(
            &p,
            "ply\nformat ascii 1.0\ncomment x\nelement vertex 2\nproperty float x\nproperty float y\n\
             property float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n\
             end_header\n1 2 3 255\n4 5 6.5 0\n3 0 1 1\n",
        )
        .unwrap();
        assert_eq!(
            read_ply_points(&p).unwrap(),
            vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]
        );
        std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5\n").unwrap();
        assert!(read_ply_points(&p).is_err());
        std::fs::write(&p, "ply\nformat binary_big_endian 1.0\nend_header\n").unwrap();
        assert!(read_ply_points(&p).is_err());
        // CRLF header lines (Windows tools) read; a binary file that is not PLY is named so
        std::fs::write(
            &p,
            "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\nproperty float x\r\n\
             property float y\r\nproperty float z\r\nend_header\r\n1 2 3\r\n",
        )
        .unwrap();
        assert_eq!(read_ply_points(&p).unwrap(), vec![[1.0, 2.0, 3.0]]);
        std::fs::write(&p, b"\x89PNG\r\n\x1a\n\xff\xfe binary").unwrap();
        let e = read_ply_points(&p).unwrap_err().to_string();
        assert!(e.contains("not a PLY file"), "{e}");
    }
}
