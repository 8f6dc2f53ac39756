//! Replays the fuzz targets of this crate's file decoders (PLY point clouds, 16-bit PNG depth
//! frames) on stable: seeds written here, the checked-in corpus and regressions, and mutations
//! of them (see `fuzz/replay.rs`); plus linear decoding time and hostile element counts.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/depth_png.rs"]
mod depth_png_target;
#[path = "../../../fuzz/targets/ply.rs"]
mod ply_target;

use activetouch_vision::io::{
    decode_depth_png, decode_ply_points, read_depth_png, write_depth_png_u16, write_ply,
};
use std::path::{Path, PathBuf};

/// A file path of this test process that no other test uses.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("activetouch-vision-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn depth_png(name: &str, width: usize, height: usize) -> Vec<u8> {
    let depth: Vec<u16> = (0..width * height)
        .map(|i| (600 + i % 400) as u16)
        .collect();
    let path = scratch(name);
    write_depth_png_u16(&path, width, height, &depth).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(path).unwrap();
    bytes
}

fn binary_ply(name: &str, n: usize) -> Vec<u8> {
    let points: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.5 * i as f64, 700.0]).collect();
    let normals = vec![[0.0, 0.0, 1.0]; n];
    let curvature = vec![0.01; n];
    let path = scratch(name);
    write_ply(&path, &points, Some((&normals, &curvature))).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(path).unwrap();
    bytes
}

fn ascii_ply(n: usize) -> Vec<u8> {
    let mut text = format!(
        "ply\nformat ascii 1.0\ncomment made by a test\nelement vertex {n}\nproperty float x\n\
         property float y\nproperty float z\nproperty uchar red\nelement face 1\n\
         property list uchar int vertex_indices\nend_header\n"
    );
    for i in 0..n {
        text.push_str(&format!("{i}.5 {} 650.25 {}\n", 2 * i, i % 256));
    }
    text.push_str("3 0 1 2\n");
    text.into_bytes()
}

#[test]
fn ply_target_replays_its_corpus() {
    let seeds = vec![
        binary_ply("seed.ply", 5),
        ascii_ply(4),
        b"ply\nformat binary_little_endian 1.0\nelement camera 1\nproperty list uchar float k\n\
          element vertex 1\nproperty double x\nproperty double y\nproperty double z\nend_header\n\
          \x02\x00\x00\x80\x3f\x00\x00\x00\x40\
          \x00\x00\x00\x00\x00\x00\xf0\x3f\x00\x00\x00\x00\x00\x00\x00\x40\x00\x00\x00\x00\x00\x00\x08\x40"
            .to_vec(),
    ];
    replay::replay("ply", ply_target::run, &seeds);
}

#[test]
fn depth_png_target_replays_its_corpus() {
    let seeds = vec![depth_png("a.png", 8, 6), depth_png("b.png", 1, 1)];
    replay::replay("depth_png", depth_png_target::run, &seeds);
}

#[test]
fn ply_decoding_time_is_linear_in_the_input() {
    let name = Path::new("t.ply");
    replay::assert_linear_time(
        "binary PLY",
        |n| binary_ply("lin.ply", n),
        |b| {
            decode_ply_points(b, name).unwrap();
        },
    );
    replay::assert_linear_time("ascii PLY", ascii_ply, |b| {
        decode_ply_points(b, name).unwrap();
    });
}

#[test]
fn depth_png_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "depth PNG",
        |n| depth_png("lin.png", 64, n),
        |b| {
            decode_depth_png(b, Path::new("t.png")).unwrap();
        },
    );
}

/// Element counts are the file's claims: a huge count with no data behind it is an error
/// about the missing data, found without looping over or reserving for the claimed count.
#[test]
fn ply_headers_declaring_huge_counts_are_refused_quickly() {
    let name = Path::new("hostile.ply");
    for format in ["ascii", "binary_little_endian"] {
        // an element without properties holds no data, whatever it claims
        let text = format!(
            "ply\nformat {format} 1.0\nelement nothing 18446744073709551615\n\
             element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
        );
        let mut bytes = text.into_bytes();
        bytes.extend(if format == "ascii" {
            b"1 2 3\n".to_vec()
        } else {
            [1.0f32, 2.0, 3.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect()
        });
        assert_eq!(
            decode_ply_points(&bytes, name).unwrap(),
            vec![[1.0, 2.0, 3.0]]
        );
        let text = format!(
            "ply\nformat {format} 1.0\nelement vertex 18446744073709551615\n\
             property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n"
        );
        let err = decode_ply_points(text.as_bytes(), name)
            .unwrap_err()
            .to_string();
        assert!(err.contains("ends inside"), "{format}: {err}");
    }
}

/// A header's size is the file's claim: a frame larger than 1032 × the file (zlib's largest
/// expansion) is refused by its size before the frame buffer is allocated (libFuzzer found a
/// valid 16 392 × 134 217 734 header that aborted the process).
#[test]
fn depth_png_headers_larger_than_their_data_are_refused() {
    let path = replay::fuzz_dir().join("regressions/depth_png/huge-header.png");
    let bytes = std::fs::read(&path).unwrap();
    let err = decode_depth_png(&bytes, Path::new("huge.png"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        format!(
            "huge.png: PNG header claims 16392 × 134217734 pixels, more than its {} bytes of \
             data can hold; the file is corrupt",
            bytes.len()
        )
    );
    let err = read_depth_png(&path).unwrap_err().to_string();
    assert!(
        err.contains("huge-header.png") && err.contains("16392 × 134217734"),
        "{err}"
    );
}

/// A legitimate depth frame compresses as far as PNG allows (all zero, the Kinect's 512 × 424,
/// and a 1920 × 1080 one) and still decodes under the size check, written by this crate and by
/// the encoder at its highest compression.
#[test]
fn highly_compressed_depth_pngs_still_decode() {
    let flat = scratch("flat.png");
    write_depth_png_u16(&flat, 512, 424, &vec![0u16; 512 * 424]).unwrap();
    let depth = read_depth_png(&flat).unwrap();
    assert_eq!((depth.width(), depth.height()), (512, 424));
    assert!(depth.to_u16_mm().iter().all(|&d| d == 0));
    for (w, h) in [(512u32, 424u32), (1920, 1080)] {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, w, h);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Sixteen);
        encoder.set_compression(png::Compression::High);
        let mut writer = encoder.write_header().unwrap();
        writer
            .write_image_data(&vec![0u8; (w * h * 2) as usize])
            .unwrap();
        writer.finish().unwrap();
        let depth = decode_depth_png(&bytes, Path::new("zeros.png"))
            .unwrap_or_else(|e| panic!("{w} × {h} ({} bytes): {e}", bytes.len()));
        assert_eq!((depth.width(), depth.height()), (w as usize, h as usize));
    }
}
