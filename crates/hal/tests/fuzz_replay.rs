//! Replays the fuzz targets of this crate's decoders of outside bytes (iCub CAN frames,
//! candump logs, TacTip PNG frames) on stable: seeds built here, the checked-in corpus and
//! regressions, and mutations of them (see `fuzz/replay.rs`); plus linear decoding time.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/can_frame.rs"]
mod can_frame_target;
#[path = "../../../fuzz/targets/candump.rs"]
mod candump_target;
#[path = "../../../fuzz/targets/tactip_png.rs"]
mod tactip_png_target;

use activetouch_hal::icub::{encode, format_line, CandumpReplay, SkinId, N_TAXELS};
use activetouch_hal::tactip::GrayFrame;

fn reading(k: u8) -> [u8; N_TAXELS] {
    std::array::from_fn(|i| (i as u8).wrapping_mul(17).wrapping_add(k))
}

fn skin(triangle: u8) -> SkinId {
    SkinId {
        class: 4,
        board: 1,
        triangle,
    }
}

/// `(id u16 LE, length, payload)` records, the layout the `can_frame` target reads.
fn can_seeds() -> Vec<Vec<u8>> {
    let mut stream = Vec::new();
    for k in 0..4u8 {
        for frame in encode(skin(k % 2), &reading(k), None) {
            stream.extend((frame.id() as u16).to_le_bytes());
            stream.push(frame.data().len() as u8);
            stream.extend(frame.data());
        }
    }
    vec![stream, candump_text(6).into_bytes()]
}

fn candump_text(n: usize) -> String {
    let mut text = String::from("# iCub fingertip, replayed\n");
    for k in 0..n {
        for (j, frame) in encode(skin(0), &reading(k as u8), None).iter().enumerate() {
            text.push_str(&format_line(
                0.01 * k as f64 + 0.001 * j as f64,
                "can0",
                frame,
            ));
            text.push('\n');
        }
    }
    text
}

fn png_of(frame: &GrayFrame) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.png");
    frame.save_png(&path).unwrap();
    std::fs::read(path).unwrap()
}

fn frame_seeds() -> Vec<Vec<u8>> {
    let pixels: Vec<u8> = (0..32 * 24).map(|i| (i * 7 % 256) as u8).collect();
    vec![
        png_of(&GrayFrame::new(32, 24, pixels).unwrap()),
        png_of(&GrayFrame::filled(3, 2, 200).unwrap()),
    ]
}

#[test]
fn can_frame_target_replays_its_corpus() {
    replay::replay("can_frame", can_frame_target::run, &can_seeds());
}

#[test]
fn candump_target_replays_its_corpus() {
    replay::replay(
        "candump",
        candump_target::run,
        &[candump_text(4).into_bytes()],
    );
}

#[test]
fn tactip_png_target_replays_its_corpus() {
    replay::replay("tactip_png", tactip_png_target::run, &frame_seeds());
    // the real TacTip frame (RGB), where the shared fixtures are present (not copied here)
    if let Some(shared) = replay::shared_dir() {
        if let Ok(real) = std::fs::read(shared.join("fixtures/real/tactip-331-raw.png")) {
            tactip_png_target::run(&real);
            let frame = GrayFrame::decode_png(&real).unwrap();
            assert_eq!((frame.width(), frame.height()), (640, 480));
        }
    }
}

#[test]
fn candump_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "candump log",
        |n| candump_text(n).into_bytes(),
        |b| {
            let replay = CandumpReplay::from_text("t", std::str::from_utf8(b).unwrap());
            assert_eq!(replay.corrupt_lines(), 0);
        },
    );
}

#[test]
fn png_frame_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "TacTip PNG frame",
        |n| {
            let pixels: Vec<u8> = (0..64 * n).map(|i| (i * 31 % 251) as u8).collect();
            png_of(&GrayFrame::new(64, n, pixels).unwrap())
        },
        |b| {
            GrayFrame::decode_png(b).unwrap();
        },
    );
}

/// A header's size is the file's claim: a frame larger than `PNG_MAX_EXPANSION` × the file is
/// refused by its size before the frame buffer is allocated (libFuzzer found a valid
/// 2 809 958 × 520 093 720 header that aborted the process).
#[test]
fn png_frame_headers_larger_than_their_data_are_refused() {
    let path = replay::fuzz_dir().join("regressions/tactip_png/huge-header.png");
    let bytes = std::fs::read(&path).unwrap();
    let err = GrayFrame::decode_png(&bytes).unwrap_err();
    assert_eq!(
        err,
        format!(
            "PNG header claims 2809958 × 520093720 pixels, more than its {} bytes of data can \
             hold; the file is corrupt",
            bytes.len()
        )
    );
    // through the file reader, the message names the file
    let err = GrayFrame::load_png(&path).unwrap_err().to_string();
    assert!(
        err.contains("huge-header.png") && err.contains("2809958 × 520093720"),
        "{err}"
    );
}

/// PNG bytes of `width × height` pixels of one colour/type, compressed as hard as the encoder can.
fn png_tightest(width: u32, height: u32, color: png::ColorType, depth: png::BitDepth) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    encoder.set_compression(png::Compression::High);
    if color == png::ColorType::Indexed {
        encoder.set_palette(vec![0u8, 0, 0, 255, 255, 255]);
        encoder.set_trns(vec![0u8, 255]);
    }
    let line = (width as usize * color.samples() * depth as usize).div_ceil(8);
    let mut writer = encoder.write_header().unwrap();
    writer
        .write_image_data(&vec![0u8; line * height as usize])
        .unwrap();
    writer.finish().unwrap();
    out
}

/// Legitimate frames compress as far as PNG allows (all black; 1-bit; a palette with
/// transparency that widens to RGBA) and still decode under the size check.
#[test]
fn highly_compressed_png_frames_still_decode() {
    let black = png_of(&GrayFrame::filled(640, 480, 0).unwrap());
    let frame = GrayFrame::decode_png(&black).unwrap();
    assert_eq!((frame.width(), frame.height()), (640, 480));
    assert!(frame.pixels().iter().all(|&p| p == 0));
    for (color, depth) in [
        (png::ColorType::Grayscale, png::BitDepth::Eight),
        (png::ColorType::Grayscale, png::BitDepth::One),
        (png::ColorType::Rgba, png::BitDepth::Sixteen),
        (png::ColorType::Indexed, png::BitDepth::One),
    ] {
        let bytes = png_tightest(1920, 1080, color, depth);
        let frame = GrayFrame::decode_png(&bytes)
            .unwrap_or_else(|e| panic!("{color:?} {depth:?} ({} bytes): {e}", bytes.len()));
        assert_eq!((frame.width(), frame.height()), (1920, 1080), "{color:?}");
    }
}
