//! The bad-input table of `docs/reliability.md`, row by row: each case runs the binary on one
//! kind of bad input (a dataset, model, setup, shape, depth frame, PLY, candump log, collection
//! journal, or a number on the command line) and checks the message the user gets, the exit
//! status (`commands::exit`: 2 = bad input) and that no panic reached the user. Every case also
//! checks that the failing command left every file in its directory byte-identical — inputs
//! and an existing file at its `--out` alike — so a failure never destroys data.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

/// One row of the table.
struct Case {
    /// The input kind, as the table's first column names it.
    kind: &'static str,
    /// What was tried.
    tried: &'static str,
    args: &'static [&'static str],
    /// Fragments the error message must contain.
    message: &'static [&'static str],
    /// The exit status the contract asks for.
    code: i32,
}

const CASES: &[Case] = &[
    // datasets
    Case {
        kind: "dataset",
        tried: "a text file named .npz",
        args: &["train", "--data", "garbage.npz", "--out", "model.bin"],
        message: &["garbage.npz", "not a readable .npz (zip) archive"],
        code: 2,
    },
    Case {
        kind: "dataset",
        tried: "a dataset cut short (first 4 KB)",
        args: &["train", "--data", "truncated.npz", "--out", "model.bin"],
        message: &["truncated.npz", "may be truncated"],
        code: 2,
    },
    Case {
        kind: "dataset",
        tried: "an .npz without the `taps` entry",
        args: &["train", "--data", "no-taps.npz", "--out", "model.bin"],
        message: &["no-taps.npz", "missing entry 'taps'"],
        code: 2,
    },
    Case {
        kind: "dataset",
        tried: "a `taps` header declaring 10¹² × 10¹² × 10 values (a 700-byte file)",
        args: &["train", "--data", "huge.npz", "--out", "model.bin"],
        message: &["huge.npz", "entry 'taps'", "too large"],
        code: 2,
    },
    Case {
        kind: "dataset",
        tried: "a file that does not exist",
        args: &[
            "likelihood",
            "--model",
            "model.bin",
            "--data",
            "absent.npz",
            "--out",
            "ll.npz",
        ],
        message: &["absent.npz", "No such file"],
        code: 2,
    },
    // models
    Case {
        kind: "model",
        tried: "a text file as the model",
        args: &[
            "likelihood",
            "--model",
            "garbage.bin",
            "--data",
            "train.npz",
            "--out",
            "ll.npz",
        ],
        message: &["garbage.bin", "bad magic", "activetouch train"],
        code: 2,
    },
    Case {
        kind: "model",
        tried: "a model cut short (first 100 bytes)",
        args: &[
            "validate",
            "--model",
            "truncated.bin",
            "--data",
            "train.npz",
            "--mode",
            "passive",
            "--thresholds",
            "0.5",
            "--seed",
            "1",
            "--out",
            "v.json",
        ],
        message: &["truncated.bin", "truncated or corrupt model payload"],
        code: 2,
    },
    // setups
    Case {
        kind: "setup",
        tried: "TOML with an unclosed table header",
        args: &["follow", "--setup", "broken.toml", "--out", "follow.json"],
        message: &["broken.toml", "TOML parse error", "line 1"],
        code: 2,
    },
    Case {
        kind: "setup",
        tried: "a setup with only a [robot] table",
        args: &["collect", "--setup", "partial.toml", "--out", "collected"],
        message: &["partial.toml", "missing field"],
        code: 2,
    },
    // shapes
    Case {
        kind: "shape",
        tried: "a disk of radius −5 mm",
        args: &[
            "follow",
            "--object",
            "negative.json",
            "--out",
            "follow.json",
        ],
        message: &["negative.json", "radius_mm", "positive"],
        code: 2,
    },
    Case {
        kind: "shape",
        tried: "JSON cut off mid-object",
        args: &[
            "vision",
            "render",
            "--object",
            "cut.json",
            "--out",
            "render.png",
        ],
        message: &["cut.json", "EOF while parsing"],
        code: 2,
    },
    // depth frames
    Case {
        kind: "depth frame",
        tried: "an 8-bit gray PNG as a depth frame",
        args: &["vision", "contour", "gray8.png", "--out", "contour.json"],
        message: &["gray8.png", "16-bit grayscale", "8 bits"],
        code: 2,
    },
    Case {
        kind: "depth frame",
        tried: "a 16-bit depth PNG cut short",
        args: &[
            "vision",
            "contour",
            "depth-cut.png",
            "--out",
            "contour.json",
        ],
        message: &["depth-cut.png", "corrupt PNG data"],
        code: 2,
    },
    Case {
        kind: "depth frame",
        tried: "text named .png",
        args: &[
            "follow",
            "--object",
            "disk:radius=20",
            "--vision",
            "garbage.png",
            "--out",
            "follow.json",
        ],
        message: &["garbage.png", "not a readable PNG"],
        code: 2,
    },
    // PLY
    Case {
        kind: "PLY",
        tried: "vertices without a `z` property",
        args: &["vision", "normals", "no-z.ply", "--out", "normals.ply"],
        message: &["no-z.ply", "no scalar property `z`"],
        code: 2,
    },
    Case {
        kind: "PLY",
        tried: "3 vertices declared, 1 present",
        args: &["vision", "normals", "short.ply", "--out", "normals.ply"],
        message: &["short.ply", "file ends inside vertex"],
        code: 2,
    },
    Case {
        kind: "PLY",
        tried: "a vertex count of 2⁶⁴ − 1",
        args: &["vision", "normals", "huge.ply", "--out", "normals.ply"],
        message: &["huge.ply", "file ends inside"],
        code: 2,
    },
    // candump logs
    Case {
        kind: "candump",
        tried: "a log of corrupt lines only",
        args: &[
            "icub",
            "dump",
            "--candump",
            "corrupt.log",
            "--out",
            "taps.npz",
        ],
        message: &[
            "corrupt.log",
            "not hexadecimal",
            "no complete fingertip reading",
            "nothing written",
        ],
        code: 2,
    },
    // TacTip frames
    Case {
        kind: "TacTip frame",
        tried: "a PNG cut short",
        args: &["pins", "detect", "frame-cut.png"],
        message: &["frame-cut.png", "corrupt PNG data"],
        code: 2,
    },
    // collection journal
    Case {
        kind: "journal",
        tried: "resuming a collection whose journal is not one",
        args: &["collect", "--setup", "setup.toml", "--out", "resume"],
        message: &[
            "collection.journal",
            "not a collection journal",
            "new output directory",
        ],
        code: 2,
    },
    // numbers on the command line
    Case {
        kind: "CLI number",
        tried: "`--bins 0`",
        args: &[
            "train",
            "--data",
            "train.npz",
            "--out",
            "model.bin",
            "--bins",
            "0",
        ],
        message: &["--bins must be at least 1"],
        code: 2,
    },
    Case {
        kind: "CLI number",
        tried: "`--epsilon nan`",
        args: &[
            "train",
            "--data",
            "train.npz",
            "--out",
            "model.bin",
            "--epsilon",
            "nan",
        ],
        message: &["--epsilon", "NaN"],
        code: 2,
    },
    Case {
        kind: "CLI number",
        tried: "`--bins -3` (clap)",
        args: &[
            "train",
            "--data",
            "train.npz",
            "--out",
            "model.bin",
            "--bins",
            "-3",
        ],
        message: &["invalid value '-3' for '--bins <BINS>'"],
        code: 2,
    },
    Case {
        kind: "CLI number",
        tried: "`--threshold 1.5`",
        args: &[
            "follow",
            "--object",
            "disk:radius=20",
            "--threshold",
            "1.5",
            "--out",
            "follow.json",
        ],
        message: &["--threshold must be in (0, 1]", "1.5"],
        code: 2,
    },
    Case {
        kind: "CLI number",
        tried: "`--alpha 2`",
        args: &["manipulate", "--alpha", "2", "--out", "manipulate.json"],
        message: &["--alpha must be in [0, 1], got 2"],
        code: 2,
    },
];

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let name = path.strip_prefix(dir).unwrap().display().to_string();
                out.insert(name, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut text = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + text.len() + 1) % 64 != 0 {
        text.push(' ');
    }
    text.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
    bytes.extend_from_slice(text.as_bytes());
    bytes.extend_from_slice(data);
    bytes
}

/// A stored (uncompressed) zip of `.npy` entries, as `numpy.savez` writes one.
fn zip_of(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    let crc = activetouch_workflow::journal::crc32;
    let (mut out, mut central) = (Vec::new(), Vec::new());
    for (name, data) in entries {
        let offset = out.len() as u32;
        let fields = |out: &mut Vec<u8>| {
            out.extend_from_slice(&20u16.to_le_bytes()); // version needed
            out.extend_from_slice(&0u16.to_le_bytes()); // flags
            out.extend_from_slice(&0u16.to_le_bytes()); // stored
            out.extend_from_slice(&0u32.to_le_bytes()); // time, date
            out.extend_from_slice(&crc(data).to_le_bytes());
            out.extend_from_slice(&(data.len() as u32).to_le_bytes());
            out.extend_from_slice(&(data.len() as u32).to_le_bytes());
            out.extend_from_slice(&(name.len() as u16).to_le_bytes());
            out.extend_from_slice(&0u16.to_le_bytes()); // extra
        };
        out.extend_from_slice(b"PK\x03\x04");
        fields(&mut out);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        central.extend_from_slice(b"PK\x01\x02");
        central.extend_from_slice(&20u16.to_le_bytes()); // version made by
        fields(&mut central);
        central.extend_from_slice(&[0u8; 6]); // comment len, disk, internal attrs
        central.extend_from_slice(&0u32.to_le_bytes()); // external attrs
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let central_at = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(b"PK\x05\x06\0\0\0\0");
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&central_at.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

fn depth_png(dir: &Path, width: usize, height: usize) -> Vec<u8> {
    let path = dir.join("scratch-depth.png");
    let depth: Vec<u16> = (0..width * height).map(|i| (700 + i % 50) as u16).collect();
    activetouch_vision::io::write_depth_png_u16(&path, width, height, &depth).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(path).unwrap();
    bytes
}

fn gray8_png(dir: &Path) -> Vec<u8> {
    let path = dir.join("scratch-gray.png");
    let pixels: Vec<u8> = (0..64 * 48).map(|i| (i % 251) as u8).collect();
    let frame = activetouch_hal::tactip::GrayFrame::new(64, 48, pixels).unwrap();
    frame.save_png(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(path).unwrap();
    bytes
}

/// The inputs every case may name, plus an existing file at each case's `--out` (the files a
/// failing command must leave alone).
fn lay_out(dir: &Path) {
    let write = |name: &str, bytes: &[u8]| std::fs::write(dir.join(name), bytes).unwrap();
    common::ok(
        dir,
        &[
            "simulate",
            "dataset",
            "--sensor",
            "icub-edge",
            "--split",
            "train",
            "--seed",
            "1",
            "--angles",
            "6",
            "--out",
            "train.npz",
        ],
    );
    common::ok(
        dir,
        &[
            "train",
            "--data",
            "train.npz",
            "--out",
            "model.bin",
            "--bins",
            "10",
        ],
    );
    let train = std::fs::read(dir.join("train.npz")).unwrap();
    let model = std::fs::read(dir.join("model.bin")).unwrap();
    write(
        "garbage.npz",
        b"these are not the taps you are looking for\n",
    );
    write("truncated.npz", &train[..4096.min(train.len() / 2)]);
    write(
        "no-taps.npz",
        &zip_of(&[("location_index.npy", npy("<i8", "(1,)", &[0; 8]))]),
    );
    write(
        "huge.npz",
        &zip_of(&[(
            "taps.npy",
            npy("<f4", "(1000000000000, 1000000000000, 10)", &[0; 64]),
        )]),
    );
    write("garbage.bin", b"not a model\n");
    write("truncated.bin", &model[..100]);
    write("broken.toml", b"[robot\nkind = \"sim\"\n");
    write("partial.toml", b"[robot]\nkind = \"sim\"\n");
    write("negative.json", br#"{"type": "disk", "radius_mm": -5}"#);
    write("cut.json", br#"{"type": "disk", "radius_mm""#);
    write("gray8.png", &gray8_png(dir));
    let depth = depth_png(dir, 64, 48);
    write("depth-cut.png", &depth[..depth.len() - 20]);
    write("garbage.png", b"a depth frame, honestly\n");
    let ply_head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n";
    write(
        "no-z.ply",
        format!("{ply_head}end_header\n1 2\n3 4\n5 6\n").as_bytes(),
    );
    write(
        "short.ply",
        format!("{ply_head}property float z\nend_header\n1 2 3\n").as_bytes(),
    );
    write(
        "huge.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\n\
          property float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
    );
    write(
        "corrupt.log",
        b"(0.100000) can0 12G#00\n(0.200000) can0 4\n",
    );
    let frame = gray8_png(dir);
    write("frame-cut.png", &frame[..frame.len() - 16]);
    // a collection to resume whose journal is not one
    let setup = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/setups/icub-angle-position-sim.toml"),
    )
    .unwrap();
    write("setup.toml", setup.as_bytes());
    std::fs::create_dir_all(dir.join("resume")).unwrap();
    write(
        "resume/collection.journal",
        b"PK\x03\x04 a zip, not a journal",
    );
    // existing outputs a failing command must not touch
    for out in [
        "ll.npz",
        "v.json",
        "follow.json",
        "render.png",
        "contour.json",
        "normals.ply",
        "taps.npz",
        "manipulate.json",
    ] {
        write(out, format!("precious {out}\n").as_bytes());
    }
    std::fs::create_dir_all(dir.join("collected")).unwrap();
    write("collected/notes.txt", b"precious notes\n");
}

#[test]
fn every_bad_input_gets_a_clear_message_and_its_exit_status_and_changes_no_file() {
    let dir = tempfile::tempdir().unwrap();
    lay_out(dir.path());
    let mut problems = Vec::new();
    let mut table = String::from(
        "| input | what was tried | the message (first line) | exit |\n|---|---|---|---|\n",
    );
    for case in CASES {
        let before = snapshot(dir.path());
        let out = common::activetouch(dir.path(), case.args);
        let err = String::from_utf8_lossy(&out.stderr);
        let code = out.status.code();
        let row = format!("{} / {}", case.kind, case.tried);
        if err.contains("panicked") {
            problems.push(format!("{row}: panicked: {err}"));
        }
        for fragment in case.message {
            if !err.contains(fragment) {
                problems.push(format!("{row}: message {err:?} lacks {fragment:?}"));
            }
        }
        let first_line = err
            .lines()
            .find(|l| l.starts_with("error"))
            .unwrap_or_default()
            .replace('|', "\\|");
        table.push_str(&format!(
            "| {} | {} | `{}` | {} |\n",
            case.kind,
            case.tried,
            first_line,
            code.map_or("signal".to_string(), |c| c.to_string())
        ));
        if code != Some(case.code) {
            problems.push(format!(
                "{row}: exit status {code:?}, expected {}",
                case.code
            ));
        }
        let after = snapshot(dir.path());
        for (name, bytes) in &before {
            match after.get(name) {
                Some(now) if now == bytes => {}
                Some(_) => problems.push(format!("{row}: changed {name}")),
                None => problems.push(format!("{row}: removed {name}")),
            }
        }
    }
    // the table of docs/reliability.md, as the binary answers today
    println!("{table}");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
