//! Every command shown in a fenced `sh` block of README.md, docs/getting-started.md,
//! docs/hardware.md and docs/distributed.md is run here, so that the documentation cannot drift from the tool.
//!
//! How each line of a block is treated (the harness knows no command by name beyond this list,
//! so whatever the docs say is what runs):
//!
//! - Each document runs in its own empty temporary directory holding symlinks to the
//!   repository's `fixtures/` and `scripts/`; its commands run in order, so a later command reads
//!   what an earlier one wrote (`train.npz` → `model.bin` → `validate`). Lines joined by a
//!   trailing `\` are one command; `# …` comments are dropped.
//! - `activetouch ARGS` runs the binary built for this test. Every file a successful command
//!   names after `--out` must exist afterwards; it must print no panic and no escape codes.
//!   Sizes are cut so the whole file runs in seconds on a debug build: `--iterations N` runs at
//!   most 200 trials, `--repeats N` at most 2, and `simulate dataset` without `--angles` gets
//!   `--angles 12` and without `--location-stride` gets `--location-stride 2`.
//! - Robots: for each command naming `rapid://…` or `egm://…`, the harness starts a fresh
//!   virtual controller (`activetouch abb serve --rapid 127.0.0.1:0 --egm-to 127.0.0.1:<free>
//!   --time-scale 20`) and points the URL at it (host and port replaced, options kept).
//!   `activetouch abb serve …` itself is started, must print its ready line and keep running
//!   for a second, and is then stopped (its `127.0.0.1:5000`-style ports become free ones).
//!   EGM motion is real time, so a `follow` over `egm://` without `--max-taps` gets
//!   `--max-taps 12` and may then end `lost` (exit 3) as well as closed.
//! - Devices that are not on this machine (a `/dev/…` path named by the command or by the
//!   setup file it reads): the command must fail with an `error:` line, exit status 1 (built
//!   without the device's feature) or 4 (device failure), no usage error and no panic; the rest
//!   of that block, which works on what the device would have produced, is skipped.
//! - A rig split over Zenoh — `activetouch node …`, or a command naming a `zenoh/NAME` device —
//!   needs its node processes running at once: built with the feature `zenoh`, its command line
//!   must parse (`ARGS --help` succeeds, so a renamed flag fails here); without the feature it is
//!   skipped with a note. crates/cli/tests/zenoh_rig.rs runs that rig itself.
//! - `cargo run [--release] -p activetouch -- ARGS` runs `activetouch ARGS`.
//!   `cargo xtask reproduce [--quick]` is checked for existence (`activetouch reproduce --help`
//!   and the xtask's `reproduce` subcommand), not run: it takes minutes; CI runs it on its own.
//!   `cargo xtask bench` and `cargo bench -p P --bench B` are checked for existence (the xtask
//!   subcommand, the bench target in `benches/Cargo.toml`). `cargo build` and `cargo test` are
//!   what runs this test, and are skipped.
//! - `python3 scripts/X.py …` runs when `python3` can import numpy, else is skipped with a note
//!   (the numpy cross-checks have their own tests).
//! - `git clone`, `cd` and `alias` are set-up lines for a reader's shell, and are skipped.
//!
//! Any other line fails the test: a new kind of command in the docs needs a rule here.

mod common;

use common::{free_udp_port, spawn_ready, KillOnDrop};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// EGM motion runs in real time (the controller's 4 ms cycle is not scaled), so a documented
/// `follow` over `egm://` is cut to this many taps unless it gives `--max-taps` itself.
const EGM_MAX_TAPS: u32 = 12;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .find(|dir| dir.join("Cargo.lock").exists() && dir.join("docs").is_dir())
        .expect("the repository root above crates/cli")
        .to_path_buf()
}

/// A command of a document: its words, the document and line it came from, its block.
#[derive(Debug, Clone)]
struct DocCommand {
    words: Vec<String>,
    line: usize,
    block: usize,
}

/// The commands of every fenced `sh` block of `text`.
fn extract(text: &str) -> Vec<DocCommand> {
    let mut commands = Vec::new();
    let mut in_block = false;
    let mut block = 0;
    let mut pending = String::new();
    let mut pending_line = 0;
    for (index, raw) in text.lines().enumerate() {
        let trimmed = raw.trim();
        if trimmed.starts_with("```") {
            if in_block {
                in_block = false;
            } else if trimmed == "```sh" || trimmed == "```bash" || trimmed == "```shell" {
                in_block = true;
                block += 1;
            }
            continue;
        }
        if !in_block {
            continue;
        }
        let code = strip_comment(raw);
        if pending.is_empty() {
            pending_line = index + 1;
        }
        let code = code.trim_end();
        if let Some(head) = code.strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        pending.push_str(code);
        let words = split_words(&pending);
        pending.clear();
        if !words.is_empty() {
            commands.push(DocCommand {
                words,
                line: pending_line,
                block,
            });
        }
    }
    commands
}

/// The line without a `# comment` (a `#` at the start or after whitespace, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut previous = ' ';
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), _) if c == q => quote = None,
            (None, '#') if previous.is_whitespace() => return &line[..i],
            _ => {}
        }
        previous = c;
    }
    line
}

/// Shell-like words: whitespace-separated, single and double quotes grouping.
fn split_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut quote = None;
    let mut any = false;
    for c in line.chars() {
        match (quote, c) {
            (None, '\'' | '"') => {
                quote = Some(c);
                any = true;
            }
            (Some(q), _) if c == q => quote = None,
            (None, c) if c.is_whitespace() => {
                if any {
                    words.push(std::mem::take(&mut word));
                    any = false;
                }
            }
            _ => {
                word.push(c);
                any = true;
            }
        }
    }
    if any {
        words.push(word);
    }
    words
}

/// The sizes a test can afford (see the module doc).
fn shrink(args: &mut Vec<String>) {
    let cap = |args: &mut Vec<String>, flag: &str, max: u64| {
        if let Some(i) = args.iter().position(|a| a == flag) {
            if let Some(value) = args.get(i + 1).and_then(|v| v.parse::<u64>().ok()) {
                args[i + 1] = value.min(max).to_string();
            }
        }
    };
    cap(args, "--iterations", 200);
    cap(args, "--repeats", 2);
    if args.len() >= 2 && args[0] == "simulate" && args[1] == "dataset" {
        for (flag, value) in [("--angles", "12"), ("--location-stride", "2")] {
            if !args.iter().any(|a| a == flag) {
                args.extend([flag.to_string(), value.to_string()]);
            }
        }
    }
}

/// A `/dev/…` path the command (or the setup file it reads) names that this machine lacks.
fn missing_device(args: &[String], dir: &Path) -> Option<String> {
    let mut texts: Vec<String> = args.to_vec();
    if let Some(i) = args.iter().position(|a| a == "--setup") {
        if let Some(setup) = args.get(i + 1) {
            texts.push(std::fs::read_to_string(dir.join(setup)).unwrap_or_default());
        }
    }
    texts
        .iter()
        .flat_map(|text| {
            text.split(|c: char| c.is_whitespace() || c == '"' || c == '\'' || c == '=')
                .filter(|w| w.starts_with("/dev/"))
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .find(|device| !Path::new(device).exists())
}

/// A running `activetouch abb serve`, stopped when dropped.
struct Server {
    child: KillOnDrop,
    rapid: Option<String>,
    egm_to: Option<String>,
}

/// Starts `activetouch abb serve args…` and waits for its ready line.
fn start_server(dir: &Path, args: &[String], what: &str) -> Server {
    let mut command = Command::new(env!("CARGO_BIN_EXE_activetouch"));
    command.current_dir(dir).args(args).stderr(Stdio::piped());
    let (child, ready) = spawn_ready(command, what);
    let field = |k: &str| ready[k].as_str().map(str::to_string);
    Server {
        rapid: field("rapid"),
        egm_to: field("egm_to"),
        child,
    }
}

/// `rapid://host:port?opts` → `rapid://<addr>?opts`.
fn point_at(url: &str, scheme: &str, addr: &str) -> String {
    let rest = &url[scheme.len() + 3..];
    let options = rest.find('?').map_or("", |i| &rest[i..]);
    format!("{scheme}://{addr}{options}")
}

/// Runs `activetouch args…` in `dir`; returns (status code, stdout, stderr).
fn activetouch(dir: &Path, args: &[String]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_activetouch"))
        .current_dir(dir)
        .args(args)
        .env("ACTIVETOUCH_LOG", "warn")
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn numpy_available() -> bool {
    Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|out| out.status.success())
}

/// Runs every command of one document; returns the notes of what was skipped.
fn run_document(name: &str) -> Vec<String> {
    let root = repo_root();
    let text = std::fs::read_to_string(root.join(name)).unwrap();
    let commands = extract(&text);
    assert!(!commands.is_empty(), "{name}: no sh blocks found");
    let dir = tempfile::tempdir().unwrap();
    for link in ["fixtures", "scripts"] {
        std::os::unix::fs::symlink(root.join(link), dir.path().join(link)).unwrap();
    }
    let mut notes = Vec::new();
    let mut skip_block = None;
    for command in commands {
        let at = format!("{name}:{}", command.line);
        if skip_block == Some(command.block) {
            notes.push(format!("{at}: skipped (needs the device output above)"));
            continue;
        }
        let words = &command.words;
        let args: Vec<String> = match words[0].as_str() {
            "activetouch" => words[1..].to_vec(),
            "cargo" => match cargo_rule(&root, dir.path(), &words[1..], &at) {
                CargoRule::Run(args) => args,
                CargoRule::Checked(note) => {
                    notes.push(format!("{at}: {note}"));
                    continue;
                }
            },
            "python3" => {
                if numpy_available() {
                    let out = Command::new("python3")
                        .current_dir(dir.path())
                        .args(&words[1..])
                        .output()
                        .unwrap();
                    assert!(
                        out.status.success(),
                        "{at}: {words:?} failed: {}",
                        String::from_utf8_lossy(&out.stderr)
                    );
                } else {
                    notes.push(format!("{at}: skipped (python3 cannot import numpy)"));
                }
                continue;
            }
            "git" | "cd" | "alias" => {
                notes.push(format!("{at}: skipped (shell set-up)"));
                continue;
            }
            other => panic!("{at}: no rule for a `{other}` command in the docs: {words:?}"),
        };
        if is_split_rig(&args) {
            notes.push(format!("{at}: {}", check_split_rig(dir.path(), &args)));
            continue;
        }
        let mut args = args;
        shrink(&mut args);
        if args.len() >= 2 && args[0] == "abb" && args[1] == "serve" {
            check_server(dir.path(), &args, &at);
            notes.push(format!("{at}: started, ready and running"));
            continue;
        }
        // A fresh virtual controller for each command that names a robot, as a real arm
        // would be ready at its start pose.
        let mut robot: Option<Server> = None;
        let mut budget_added = false;
        for (i, arg) in args.clone().iter().enumerate() {
            for scheme in ["rapid", "egm"] {
                if arg.starts_with(&format!("{scheme}://")) {
                    let server = robot.get_or_insert_with(|| {
                        let egm = format!("127.0.0.1:{}", free_udp_port());
                        let serve: Vec<String> = [
                            "abb",
                            "serve",
                            "--rapid",
                            "127.0.0.1:0",
                            "--egm-to",
                            &egm,
                            "--time-scale",
                            "20",
                        ]
                        .map(String::from)
                        .to_vec();
                        start_server(dir.path(), &serve, &at)
                    });
                    let addr = match scheme {
                        "rapid" => server.rapid.clone(),
                        _ => server.egm_to.clone(),
                    }
                    .expect("the virtual controller's address");
                    args[i] = point_at(arg, scheme, &addr);
                    if scheme == "egm" && !args.iter().any(|a| a == "--max-taps") {
                        budget_added = true;
                    }
                }
            }
        }
        if budget_added {
            args.extend(["--max-taps".to_string(), EGM_MAX_TAPS.to_string()]);
        }
        let started = Instant::now();
        let (code, _stdout, stderr) = activetouch(dir.path(), &args);
        assert!(
            !stderr.contains("panicked"),
            "{at}: {args:?} panicked: {stderr}"
        );
        assert!(
            !stderr.contains('\x1b'),
            "{at}: {args:?}: escape codes on a non-terminal stderr: {stderr:?}"
        );
        if let Some(device) = missing_device(&args, dir.path()) {
            assert!(
                matches!(code, Some(1) | Some(4)) && stderr.contains("error:"),
                "{at}: {args:?} names {device}, absent here: it should fail with exit 1 or 4 \
                 and an error line, got {code:?}: {stderr}"
            );
            assert!(
                !stderr.contains("Usage:"),
                "{at}: {args:?} is not a valid command line: {stderr}"
            );
            notes.push(format!(
                "{at}: {device} absent: failed as it should ({code:?})"
            ));
            skip_block = Some(command.block);
            continue;
        }
        drop(robot);
        // A run cut short by the harness's tap budget may end `lost` (exit 3).
        let accepted: &[i32] = if budget_added { &[0, 3] } else { &[0] };
        assert!(
            code.is_some_and(|c| accepted.contains(&c)),
            "{at}: {args:?} failed ({code:?}): {stderr}"
        );
        for out in args.windows(2).filter(|w| w[0] == "--out").map(|w| &w[1]) {
            assert!(
                dir.path().join(out).exists(),
                "{at}: {args:?} succeeded but wrote no {out}"
            );
        }
        notes.push(format!(
            "{at}: ran in {:.1} s",
            started.elapsed().as_secs_f64()
        ));
    }
    notes
}

/// `activetouch node …`, or a command reaching a node through a `zenoh/NAME` device.
fn is_split_rig(args: &[String]) -> bool {
    args.first().is_some_and(|a| a == "node") || args.iter().any(|a| a.starts_with("zenoh/"))
}

/// A split-rig command line must parse in a binary built with `zenoh`.
fn check_split_rig(dir: &Path, args: &[String]) -> String {
    if !cfg!(feature = "zenoh") {
        return "skipped (needs the feature zenoh; zenoh_rig.rs runs the split rig)".into();
    }
    let mut help = args.to_vec();
    help.push("--help".into());
    let (code, _stdout, stderr) = activetouch(dir, &help);
    assert_eq!(
        code,
        Some(0),
        "{args:?} is not a valid command line of the zenoh build: {stderr}"
    );
    "command line parsed (zenoh build; zenoh_rig.rs runs the split rig)".into()
}

enum CargoRule {
    Run(Vec<String>),
    Checked(String),
}

fn cargo_rule(root: &Path, dir: &Path, words: &[String], at: &str) -> CargoRule {
    let words: Vec<&str> = words.iter().map(String::as_str).collect();
    match words.as_slice() {
        ["run", rest @ ..] => {
            let separator = rest.iter().position(|w| *w == "--");
            let before = &rest[..separator.unwrap_or(rest.len())];
            assert!(
                before.windows(2).any(|w| w == ["-p", "activetouch"]),
                "{at}: `cargo run` of something other than activetouch: {words:?}"
            );
            let args = separator.map_or(Vec::new(), |i| rest[i + 1..].to_vec());
            CargoRule::Run(args.into_iter().map(String::from).collect())
        }
        ["xtask", "reproduce", ..] => {
            let (code, _, stderr) = activetouch(dir, &["reproduce".into(), "--help".into()]);
            assert_eq!(
                code,
                Some(0),
                "{at}: activetouch reproduce --help: {stderr}"
            );
            let xtask = std::fs::read_to_string(root.join("xtask/src/main.rs")).unwrap();
            assert!(
                xtask.contains("\"reproduce\""),
                "{at}: the xtask has no reproduce"
            );
            CargoRule::Checked("exists (xtask reproduce; not run here)".into())
        }
        ["xtask", "bench", ..] => {
            let xtask = std::fs::read_to_string(root.join("xtask/src/main.rs")).unwrap();
            assert!(xtask.contains("\"bench\""), "{at}: the xtask has no bench");
            CargoRule::Checked("exists (xtask bench; not run here)".into())
        }
        ["xtask", "test", ..] | ["build", ..] | ["test", ..] => {
            CargoRule::Checked("skipped (this test is part of it)".into())
        }
        ["bench", rest @ ..] => {
            let benches = std::fs::read_to_string(root.join("benches/Cargo.toml")).unwrap();
            if let Some(i) = rest.iter().position(|w| *w == "--bench") {
                let name = rest[i + 1];
                assert!(
                    benches.contains(&format!("name = \"{name}\"")),
                    "{at}: no bench target `{name}` in benches/Cargo.toml"
                );
            }
            CargoRule::Checked("exists (bench target; not run here)".into())
        }
        _ => panic!("{at}: no rule for `cargo {}`", words.join(" ")),
    }
}

/// `abb serve …` as documented: it starts, prints its ready line and keeps running.
fn check_server(dir: &Path, args: &[String], at: &str) {
    let mut args = args.to_vec();
    for i in 0..args.len() {
        if matches!(args[i].as_str(), "--rapid" | "--egm-to" | "--egm-bind") {
            if let Some(addr) = args.get(i + 1).cloned() {
                let host = addr.rsplit_once(':').map_or(addr.as_str(), |(h, _)| h);
                let port = if args[i] == "--rapid" {
                    0
                } else {
                    free_udp_port()
                };
                args[i + 1] = format!("{host}:{port}");
            }
        }
    }
    let mut server = start_server(dir, &args, at);
    std::thread::sleep(Duration::from_secs(1));
    assert!(
        server.child.0.try_wait().unwrap().is_none(),
        "{at}: {args:?} stopped by itself"
    );
}

#[test]
fn the_parser_reads_blocks_continuations_and_comments() {
    let text = "intro\n```sh\na --x 1 \\\n    --y 2   # comment\n# only a comment\nb 'q r' #c\n```\n```text\nnot run\n```\n";
    let commands = extract(text);
    let words: Vec<Vec<String>> = commands.iter().map(|c| c.words.clone()).collect();
    assert_eq!(
        words,
        vec![vec!["a", "--x", "1", "--y", "2"], vec!["b", "q r"],]
            .into_iter()
            .map(|w| w.into_iter().map(String::from).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    );
    assert_eq!(commands[0].line, 3);
    let mut args: Vec<String> = ["validate", "--iterations", "10000"]
        .map(String::from)
        .to_vec();
    shrink(&mut args);
    assert_eq!(args[2], "200");
    assert_eq!(
        point_at("egm://0.0.0.0:6510?realtime=80", "egm", "127.0.0.1:9"),
        "egm://127.0.0.1:9?realtime=80"
    );
}

#[test]
fn readme_commands_run() {
    for note in run_document("README.md") {
        eprintln!("{note}");
    }
}

#[test]
fn getting_started_commands_run() {
    for note in run_document("docs/getting-started.md") {
        eprintln!("{note}");
    }
}

#[test]
fn distributed_commands_run() {
    for note in run_document("docs/distributed.md") {
        eprintln!("{note}");
    }
}

#[test]
fn hardware_commands_run() {
    for note in run_document("docs/hardware.md") {
        eprintln!("{note}");
    }
}
