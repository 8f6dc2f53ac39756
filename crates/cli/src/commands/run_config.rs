//! `--setup FILE` and `--run-dir DIR`, the global options of the run commands.
//!
//! - `--setup FILE`: the commands that read a setup (`train`, `likelihood`, `validate`,
//!   `follow`, `manipulate`, `collect`) take it themselves and merge its `[<command>]` table
//!   as typed options (`activetouch_rig::config`: setup values first, flags win); here it is
//!   only moved after the subcommand, wherever it was given, and read for the run directory.
//! - `--run-dir DIR` (any run command): a self-describing run directory — `manifest.json` with the
//!   command, the fully resolved arguments, the version, seed, setup, status (the word of the
//!   exit status: `ok`, `lost`, `device-failure`, `stopped`, `bad-input`, `failed`, with the
//!   error of a run that did not succeed) and elapsed time, plus a copy of the command's output
//!   (or the output itself when `--out` is not given) and figures drawn from it under
//!   `figures/` (SVG + PNG; see `activetouch_experiments::run_figures`), which the manifest
//!   lists. A relative `--record FILE` (the MCAP recording) is written inside the directory.
//!
//! Both are global options: before the subcommand or after it. `--setup` on a command that
//! reads no setup (`simulate`, `vision`, …) is an error, not ignored. A run directory holds one
//! run: a directory whose run succeeded is refused; one whose run failed is replaced with
//! `--force` (and the message says so); `collect` resumes in its own directory.

use activetouch_experiments::run_figures;
use activetouch_workflow::{RunDir, Setup};
use anyhow::{bail, Context, Result};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Commands that read `--setup` themselves, as typed options.
const SETUP_COMMANDS: [&str; 6] = [
    "train",
    "likelihood",
    "validate",
    "follow",
    "manipulate",
    "collect",
];

/// Arguments after `--setup` / `--run-dir` expansion.
pub struct Expanded {
    pub argv: Vec<OsString>,
    pub run_dir: Option<PathBuf>,
    pub command: String,
    pub setup: Option<(PathBuf, Setup)>,
    /// `--out` of the command, when it has one.
    pub out: Option<PathBuf>,
    /// `--force`: a run directory holding a failed run may be replaced.
    pub force: bool,
}

/// Expands the raw command line.
pub fn expand(argv: Vec<OsString>) -> Result<Expanded> {
    let mut args: Vec<String> = Vec::with_capacity(argv.len());
    for a in argv {
        match a.into_string() {
            Ok(s) => args.push(s),
            Err(a) => bail!("argument {a:?} is not valid UTF-8"),
        }
    }
    let Some(sub) = subcommand_index(&args) else {
        return Ok(Expanded {
            argv: args.into_iter().map(OsString::from).collect(),
            run_dir: None,
            command: String::new(),
            setup: None,
            out: None,
            force: false,
        });
    };
    let command = args[sub].clone();
    // `--run-dir` and `--setup` are global: before the subcommand or after it.
    let run_dir = take_option(&mut args, 1, "--run-dir")?.map(PathBuf::from);
    let setup_path = take_option(&mut args, 1, "--setup")?;
    let force = take_flag(&mut args, 1, "--force");
    let sub = subcommand_index(&args).expect("only options were removed");
    let mut setup = None;
    match setup_path {
        // The command's own `--setup`, wherever it was given, goes back right after the
        // subcommand; it is kept here for the run directory's copy.
        Some(path) if SETUP_COMMANDS.contains(&command.as_str()) => {
            args.splice(sub + 1..sub + 1, ["--setup".to_string(), path.clone()]);
            let path = PathBuf::from(path);
            let loaded = Setup::load(&path)?;
            setup = Some((path, loaded));
        }
        Some(_) => bail!(
            "--setup applies to {}, not to `{command}`",
            SETUP_COMMANDS.join(", ")
        ),
        None => {}
    }
    if let Some(dir) = &run_dir {
        if !args[sub + 1..]
            .iter()
            .any(|a| a == "--out" || a.starts_with("--out="))
        {
            if let Some(name) = default_output(&command) {
                args.push("--out".into());
                args.push(dir.join(name).display().to_string());
            }
        }
    }
    if let Some(dir) = &run_dir {
        place_in_run_dir(&mut args[sub + 1..], "--record", dir);
    }
    let out = find_option(&args[sub + 1..], "--out").map(PathBuf::from);
    Ok(Expanded {
        argv: args.into_iter().map(OsString::from).collect(),
        run_dir,
        command,
        setup,
        out,
        force,
    })
}

/// Removes a bare `name` switch from `args[from..]`; whether it was there.
fn take_flag(args: &mut Vec<String>, from: usize, name: &str) -> bool {
    match args.iter().skip(from).position(|a| a == name) {
        Some(k) => {
            args.remove(from + k);
            true
        }
        None => false,
    }
}

/// Where the subcommand is: the first word after the program that is neither a global option
/// nor the value of one (`--log`, `--run-dir` and `--setup` take a value).
fn subcommand_index(args: &[String]) -> Option<usize> {
    let mut i = 1;
    while i < args.len() && args[i].starts_with('-') {
        let takes_value = matches!(args[i].as_str(), "--log" | "--run-dir" | "--setup");
        i += if takes_value { 2 } else { 1 };
    }
    (i < args.len()).then_some(i)
}

fn default_output(command: &str) -> Option<&'static str> {
    Some(match command {
        "train" => "model.bin",
        "likelihood" => "loglik.npz",
        "validate" => "validation.json",
        "follow" | "manipulate" => "run.json",
        "collect" => "collection",
        "reproduce" => "reproduce",
        _ => return None,
    })
}

/// Removes `name VALUE` or `name=VALUE` from `args[from..]` and returns the value.
fn take_option(args: &mut Vec<String>, from: usize, name: &str) -> Result<Option<String>> {
    let prefix = format!("{name}=");
    let mut k = from;
    while k < args.len() {
        if args[k] == name {
            if k + 1 >= args.len() {
                bail!("{name} needs a value");
            }
            let value = args.remove(k + 1);
            args.remove(k);
            return Ok(Some(value));
        }
        if let Some(v) = args[k].strip_prefix(&prefix) {
            let v = v.to_string();
            args.remove(k);
            return Ok(Some(v));
        }
        k += 1;
    }
    Ok(None)
}

/// Puts a relative path given to option `name` inside the run directory `dir`.
fn place_in_run_dir(args: &mut [String], name: &str, dir: &Path) {
    let prefix = format!("{name}=");
    let inside = |value: &str| match Path::new(value) {
        p if p.is_relative() => dir.join(p).display().to_string(),
        _ => value.to_string(),
    };
    for k in 0..args.len() {
        if args[k] == name && k + 1 < args.len() {
            args[k + 1] = inside(&args[k + 1]);
        } else if let Some(value) = args[k].strip_prefix(&prefix) {
            args[k] = format!("{prefix}{}", inside(value));
        }
    }
}

fn find_option(args: &[String], name: &str) -> Option<String> {
    let prefix = format!("{name}=");
    args.iter().enumerate().find_map(|(k, a)| {
        if a == name {
            args.get(k + 1).cloned()
        } else {
            a.strip_prefix(&prefix).map(str::to_string)
        }
    })
}

/// Starts the run directory (if requested) before the command runs.
pub fn begin(expanded: &Expanded) -> Result<Option<(RunDir, std::time::Instant)>> {
    let Some(dir) = &expanded.run_dir else {
        return Ok(None);
    };
    // One run per directory: a second one would overwrite the first's manifest and outputs
    // and leave its figures mixed with the new ones. `collect` resumes in its own directory.
    let previous = dir.join("manifest.json");
    if expanded.command != "collect" && previous.exists() {
        let old = std::fs::read(&previous)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok());
        let field = |key: &str| {
            old.as_ref()
                .and_then(|m| m[key].as_str().or_else(|| m["config"][key].as_str()))
                .map(str::to_string)
        };
        let command = field("command").unwrap_or_else(|| "?".into());
        let status = field("status").unwrap_or_else(|| "?".into());
        let shown = dir.display();
        if status == "ok" {
            bail!(
                "--run-dir {shown}: it already holds a run (`{command}`, status {status}, see its \
                 manifest.json), which is kept; give a new directory"
            );
        }
        if !expanded.force {
            bail!(
                "--run-dir {shown}: it holds a run that did not succeed (`{command}`, status \
                 {status}); add --force to replace it, or give a new directory"
            );
        }
        std::fs::remove_dir_all(dir)
            .with_context(|| format!("--force: removing the failed run in {shown}"))?;
    }
    let manifest = manifest(expanded, "running", None);
    let run = RunDir::create(dir, &expanded.command, seed_of(expanded), &manifest)
        .with_context(|| format!("creating the run directory {}", dir.display()))?;
    Ok(Some((run, std::time::Instant::now())))
}

/// Finishes the run directory: a copy of the output, the figures drawn from it, the setup, and
/// the final manifest. A figure that cannot be drawn does not fail the run: the manifest says
/// why under `figures_error`. A failed run that still wrote its output during this run (a
/// follow whose robot failed mid-run logs the taps so far) gets the copy and figures too.
pub fn finish(
    expanded: &Expanded,
    run: Option<(RunDir, std::time::Instant)>,
    result: &Result<()>,
) -> Result<()> {
    let Some((run, started)) = run else {
        return Ok(());
    };
    let status = match result {
        Ok(()) => "ok",
        Err(error) => super::exit::exit_kind(error).status(),
    };
    let elapsed = started.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    let mut figures_error = None;
    let started_wall = std::time::SystemTime::now() - started.elapsed();
    let written_by_this_run = |out: &Path| {
        std::fs::metadata(out)
            .and_then(|m| m.modified())
            .is_ok_and(|modified| modified >= started_wall)
    };
    let output = expanded
        .out
        .as_ref()
        .filter(|out| result.is_ok() || written_by_this_run(out));
    if let Some(out) = output {
        copy_into(out, run.root())?;
        // The training data: the flag, else the setup's [train] `data`.
        let data = (expanded.command == "train")
            .then(|| {
                find_option(&string_args(expanded), "--data")
                    .or_else(|| {
                        let (_, setup) = expanded.setup.as_ref()?;
                        let table = setup.command_table("train")?;
                        table.get("data")?.as_str().map(str::to_string)
                    })
                    .map(PathBuf::from)
            })
            .flatten();
        match run_figures::figures_for_run(&expanded.command, out, data.as_deref(), run.root()) {
            Ok(written) => figures = written,
            Err(error) => {
                eprintln!("warning: the run's figures could not be drawn: {error}");
                figures_error = Some(error.to_string());
            }
        }
    }
    if let Some((path, _)) = &expanded.setup {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        super::write_output(&run.file("setup.toml"), text)?;
    }
    let mut manifest = manifest(expanded, status, Some(elapsed));
    if let Err(error) = result {
        manifest["error"] = super::error_report(error).into();
    }
    if let Some(error) = figures_error {
        manifest["figures_error"] = error.into();
    }
    // A seed the command line left at its default is the one the output records.
    let seed = seed_of(expanded).or_else(|| {
        let out = expanded
            .out
            .as_ref()
            .filter(|out| result.is_ok() || written_by_this_run(out))?;
        let text = std::fs::read(out).ok()?;
        serde_json::from_slice::<serde_json::Value>(&text).ok()?["seed"].as_u64()
    });
    run.finish(&expanded.command, seed, &manifest, &figures)
        .with_context(|| format!("updating {}", run.root().join("manifest.json").display()))?;
    Ok(())
}

fn manifest(expanded: &Expanded, status: &str, elapsed_s: Option<f64>) -> serde_json::Value {
    serde_json::json!({
        "arguments": expanded.argv.iter().skip(1).map(|a| a.to_string_lossy()).collect::<Vec<_>>(),
        "setup": expanded.setup.as_ref().map(|(p, s)| serde_json::json!({"path": p, "resolved": s})),
        "output": expanded.out,
        "status": status,
        "elapsed_s": elapsed_s,
    })
}

fn string_args(expanded: &Expanded) -> Vec<String> {
    expanded
        .argv
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect()
}

fn seed_of(expanded: &Expanded) -> Option<u64> {
    find_option(&string_args(expanded), "--seed").and_then(|s| s.parse().ok())
}

/// Copies an output file or directory into the run directory, unless it is already inside it.
fn copy_into(out: &Path, root: &Path) -> Result<()> {
    if out.starts_with(root) || !out.exists() {
        return Ok(());
    }
    let name = out.file_name().context("output path has no file name")?;
    let target = root.join(name);
    if out.is_dir() {
        copy_dir(out, &target)
    } else {
        std::fs::copy(out, &target)
            .map(|_| ())
            .with_context(|| format!("copying {} into {}", out.display(), root.display()))
    }
}

fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}
