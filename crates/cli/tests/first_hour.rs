//! What a new user meets in the first hour: exit statuses that say what kind of failure it was
//! (docs/exit-codes.md), outputs that never overwrite an input, progress on a non-terminal
//! stderr without escape codes, and `--help` that describes every flag with an example.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn code_and_error(out: &Output) -> (Option<i32>, String) {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    (out.status.code(), err)
}

/// A small iCub dataset pair and a model trained on the first, in a fresh directory.
fn trained() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    common::simulate_icub_datasets(dir.path());
    common::ok(
        dir.path(),
        &["train", "--data", "train.npz", "--out", "model.bin"],
    );
    dir
}

#[test]
fn bad_input_exits_2_device_failure_4_and_other_errors_1() {
    let dir = trained();
    let d = dir.path();
    std::fs::write(d.join("garbage.npz"), b"not a zip").unwrap();
    // Bad input: flag values, unreadable or invalid files.
    for args in [
        vec!["train", "--data", "garbage.npz", "--out", "m2.bin"],
        vec!["train", "--data", "missing.npz", "--out", "m2.bin"],
        vec![
            "train",
            "--data",
            "train.npz",
            "--bins",
            "0",
            "--out",
            "m2.bin",
        ],
        vec![
            "validate",
            "--model",
            "garbage.npz",
            "--data",
            "test.npz",
            "--mode",
            "passive",
            "--thresholds",
            "0.5",
            "--out",
            "v.json",
        ],
        vec![
            "validate",
            "--model",
            "model.bin",
            "--data",
            "test.npz",
            "--mode",
            "passive",
            "--thresholds",
            "1.5",
            "--out",
            "v.json",
        ],
        vec![
            "simulate",
            "dataset",
            "--sensor",
            "no-such-sensor",
            "--split",
            "train",
            "--out",
            "x.npz",
        ],
        vec![
            "follow",
            "--object",
            "fixtures-missing-shape.json",
            "--robot",
            "sim",
            "--out",
            "r.json",
        ],
        vec!["vision", "contour", "garbage.npz", "--out", "c.json"],
        vec!["abb", "serve", "--time-scale", "-1"],
        vec![
            "follow",
            "--object",
            "disk:radius=20",
            "--robot",
            "rapid://127.0.0.1:99999",
            "--out",
            "r.json",
        ],
        vec!["train", "--no-such-flag"],
    ] {
        let (code, err) = code_and_error(&run(d, &args));
        assert_eq!(code, Some(2), "{args:?} should be bad input (2): {err}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
    // The out-of-range port is named as such.
    let (_, err) = code_and_error(&run(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--robot",
            "rapid://127.0.0.1:99999",
            "--out",
            "r.json",
        ],
    ));
    assert!(
        err.contains("port `99999` is not a port number (1–65535)"),
        "{err}"
    );

    // Device failure: nothing listens on the RAPID port.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port(); // the listener is dropped here, so the port refuses connections
    let robot = format!("rapid://127.0.0.1:{port}");
    let (code, err) = code_and_error(&run(
        d,
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--robot",
            &robot,
            "--out",
            "r.json",
        ],
    ));
    assert_eq!(
        code,
        Some(4),
        "an unreachable robot is a device failure: {err}"
    );

    // Other errors: an output that cannot be written.
    let (code, err) = code_and_error(&run(
        d,
        &[
            "train",
            "--data",
            "train.npz",
            "--out",
            "no-such-dir/sub/model.bin",
        ],
    ));
    assert!(matches!(code, Some(1) | Some(2)), "{code:?}: {err}");
    assert!(err.contains("no-such-dir"), "{err}");
}

#[test]
fn no_command_overwrites_its_input() {
    let dir = trained();
    let d = dir.path();
    std::os::unix::fs::symlink(d.join("train.npz"), d.join("alias.npz")).unwrap();
    let before = std::fs::read(d.join("train.npz")).unwrap();
    for args in [
        vec!["train", "--data", "train.npz", "--out", "train.npz"],
        vec!["train", "--data", "train.npz", "--out", "./alias.npz"],
        vec![
            "likelihood",
            "--model",
            "model.bin",
            "--data",
            "train.npz",
            "--out",
            "train.npz",
        ],
        vec![
            "likelihood",
            "--model",
            "model.bin",
            "--data",
            "test.npz",
            "--out",
            "model.bin",
        ],
        vec![
            "validate",
            "--model",
            "model.bin",
            "--data",
            "test.npz",
            "--mode",
            "passive",
            "--thresholds",
            "0.5",
            "--iterations",
            "10",
            "--out",
            "test.npz",
        ],
    ] {
        let (code, err) = code_and_error(&run(d, &args));
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("is the same file as"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(d.join("train.npz")).unwrap(), before);

    common::ok(
        d,
        &[
            "vision",
            "render",
            "--object",
            "disk:radius=50",
            "--out",
            "depth.png",
        ],
    );
    let depth = std::fs::read(d.join("depth.png")).unwrap();
    let (code, err) = code_and_error(&run(
        d,
        &["vision", "contour", "depth.png", "--out", "depth.png"],
    ));
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(std::fs::read(d.join("depth.png")).unwrap(), depth);

    // An output whose extension does not fit the format is written, with a warning.
    let out = common::ok(d, &["train", "--data", "train.npz", "--out", "model.json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning: --out model.json"), "{err}");
}

#[test]
fn long_work_reports_progress_on_a_plain_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(dir.path())
        .env("ACTIVETOUCH_PROGRESS_S", "0")
        .args(["--log", "info"])
        .args([
            "simulate",
            "dataset",
            "--sensor",
            "icub-edge",
            "--split",
            "train",
        ])
        .args(["--angles", "6", "--location-stride", "3", "--out", "d.npz"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("simulate dataset: "))
        .collect();
    assert!(lines.len() > 2, "status lines expected: {err}");
    assert!(lines.last().unwrap().contains("(100%)"), "{err}");
    assert!(
        !out.stderr.contains(&0x1b),
        "no escape codes off a terminal: {err:?}"
    );
}

/// `activetouch <args>` in `dir` with status lines every `interval_s` seconds off a terminal.
fn run_with_progress(dir: &Path, interval_s: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(dir)
        .env("ACTIVETOUCH_PROGRESS_S", interval_s)
        .env_remove("ACTIVETOUCH_LOG")
        .args(args)
        .output()
        .unwrap()
}

/// The stderr lines of one reporter (`label: …`), checked to be plain text.
fn status_lines(out: &Output, label: &str) -> Vec<String> {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.stderr.contains(&0x1b),
        "escape codes off a terminal: {err:?}"
    );
    err.lines()
        .filter(|l| l.starts_with(&format!("{label}: ")))
        .map(str::to_string)
        .collect()
}

#[test]
fn train_and_follow_report_progress_on_stderr_and_keep_stdout_for_results() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::simulate_icub_datasets(d);
    let out = run_with_progress(d, "0", &["train", "--data", "train.npz", "--out", "m.bin"]);
    assert!(out.status.success(), "{:?}", out);
    let lines = status_lines(&out, "train");
    assert!(
        lines.iter().any(|l| l.ends_with("— loading train.npz"))
            && lines.iter().any(|l| l.contains("— training on ")),
        "{lines:#?}"
    );
    let last = lines.last().unwrap();
    assert!(
        last.contains("3/3 steps (100%)") && last.contains("done in"),
        "{last}"
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        stdout.starts_with("trained ") && stdout.lines().count() == 1,
        "{stdout}"
    );

    // --quiet: the same command shows no progress at all
    let quiet = run_with_progress(
        d,
        "0",
        &["--quiet", "train", "--data", "train.npz", "--out", "m2.bin"],
    );
    assert!(quiet.status.success());
    assert!(status_lines(&quiet, "train").is_empty(), "{quiet:?}");

    // follow: the rig being opened (its model trained) and every tap, up to the budget
    let out = run_with_progress(
        d,
        "0",
        &[
            "follow",
            "--object",
            "disk:radius=20",
            "--max-taps",
            "12",
            "--out",
            "f.json",
        ],
    );
    assert_eq!(out.status.code(), Some(3), "the budget is spent: {out:?}");
    let lines = status_lines(&out, "follow");
    assert!(lines[0].contains("— opening the rig"), "{lines:#?}");
    for taps in 1..=12 {
        assert!(
            lines
                .iter()
                .any(|l| l.starts_with(&format!("follow: {taps} taps,"))),
            "no line at {taps} taps: {lines:#?}"
        );
    }
    let last = lines.last().unwrap();
    assert!(
        last.starts_with("follow: 12 taps,") && last.contains("done in"),
        "{last}"
    );
    assert!(last.ends_with("budget"), "{last}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        stdout.starts_with("disk") && stdout.contains("12 taps"),
        "stdout holds the result line only: {stdout}"
    );
}

#[test]
fn collect_reports_progress_of_this_run_and_names_a_resumed_journal() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let setup = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/setups/icub-angle-position-sim.toml"),
    )
    .unwrap()
    .replace(
        "locations = { start_mm = 0, step_mm = 1, count = 18 }",
        "locations = { start_mm = 0, step_mm = 1, count = 3 }",
    )
    .replace(
        "identities = { start_deg = 0, step_deg = 5, count = 72 }",
        "identities = { start_deg = 0, step_deg = 30, count = 4 }",
    )
    .replace("repeats = 5", "repeats = 2");
    std::fs::write(d.join("small.toml"), setup).unwrap();
    let collect = |extra: &[&str]| {
        let mut args = vec!["collect", "--setup", "small.toml", "--out", "c"];
        args.extend_from_slice(extra);
        run_with_progress(d, "0", &args)
    };
    let first = collect(&["--max-taps", "10"]);
    assert!(first.status.success(), "{first:?}");
    let lines = status_lines(&first, "collect");
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("collect: 10/24 taps (41%)")),
        "{lines:#?}"
    );
    let report: serde_json::Value = serde_json::from_slice(&first.stdout).unwrap();
    assert_eq!(report["taps_done"], 10, "{report}");

    let second = collect(&[]);
    assert!(second.status.success(), "{second:?}");
    let lines = status_lines(&second, "collect");
    let last = lines.last().unwrap();
    assert!(
        last.starts_with("collect: 14/14 taps (100%)")
            && last.contains("done in")
            && last.ends_with("— resumed after the journal's 10 taps"),
        "{lines:#?}"
    );
    let report: serde_json::Value = serde_json::from_slice(&second.stdout).unwrap();
    assert_eq!(report["taps"], 24, "{report}");
}

#[test]
fn setup_is_offered_where_it_is_read_and_refused_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for command in ["train", "likelihood", "validate"] {
        let out = run(d, &[command, "--help"]);
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            help.contains("--setup FILE") && help.contains(&format!("[{command}]")),
            "{command} --help does not offer --setup:\n{help}"
        );
    }
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/setups/icub-angle-position-sim.toml"),
        d.join("s.toml"),
    )
    .unwrap();
    let out = run(
        d,
        &["simulate", "dataset", "--setup", "s.toml", "--out", "x.npz"],
    );
    let (code, err) = code_and_error(&out);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--setup applies to train, likelihood, validate"),
        "{err}"
    );
    assert!(!d.join("x.npz").exists());
}

#[test]
fn every_flag_is_described_and_every_command_shows_an_example() {
    let dir = tempfile::tempdir().unwrap();
    let commands: &[&[&str]] = &[
        &["train"],
        &["likelihood"],
        &["validate"],
        &["simulate"],
        &["simulate", "dataset"],
        &["simulate", "examples"],
        &["simulate", "tap"],
        &["vision"],
        &["abb"],
        &["pins"],
        &["icub"],
        &["reproduce"],
    ];
    let subcommands: &[&[&str]] = &[
        &["vision", "contour"],
        &["vision", "render"],
        &["vision", "capture"],
        &["vision", "normals"],
        &["abb", "serve"],
        &["pins", "detect"],
        &["pins", "track"],
        &["pins", "render"],
        &["icub", "dump"],
    ];
    for command in subcommands {
        let mut args = command.to_vec();
        args.push("-h");
        let out = run(dir.path(), &args);
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}");
        assert_every_flag_described(&args, &help);
    }
    for command in commands {
        let mut args = command.to_vec();
        args.push("-h");
        let out = run(dir.path(), &args);
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}");
        assert!(
            help.contains("Example"),
            "{args:?} shows no example:\n{help}"
        );
        assert_every_flag_described(&args, &help);
    }
}

fn assert_every_flag_described(args: &[&str], help: &str) {
    {
        let options = help.split("\nExample").next().unwrap_or("");
        let lines: Vec<&str> = options.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let entry = line.trim_start();
            if !entry.starts_with("--") && !entry.starts_with('-') {
                continue;
            }
            // clap writes the description after the flag, or on the next, deeper line.
            let same_line = entry.split_once("  ").map_or("", |(_, r)| r.trim());
            let next_line = lines.get(i + 1).map_or("", |next| {
                let indent = |l: &str| l.len() - l.trim_start().len();
                if indent(next) > indent(line) && !next.trim_start().starts_with('-') {
                    next.trim()
                } else {
                    ""
                }
            });
            assert!(
                !same_line.is_empty() || !next_line.is_empty(),
                "{args:?}: `{entry}` has no description:\n{help}"
            );
        }
    }
}

#[test]
fn validate_defaults_its_seed_like_the_other_commands() {
    let dir = trained();
    common::ok(
        dir.path(),
        &[
            "validate",
            "--model",
            "model.bin",
            "--data",
            "test.npz",
            "--mode",
            "passive",
            "--thresholds",
            "0.5",
            "--iterations",
            "20",
            "--out",
            "v.json",
        ],
    );
}
