//! `--setup FILE` and `--run-dir DIR` for every run command.
//!
//! - `--setup FILE` (on `train`, `likelihood`, `validate`, `follow`, `manipulate`): the setup's
//!   `[<command>]` table supplies flags — a key is the long flag name (`bins = 100`,
//!   `thresholds = [0.5, 0.8]`, `object = "disk:radius=20"`), `true` is a bare switch — and the
//!   setup's `seed` and robot address fill `--seed` / `--robot` where the command has them. Flags
//!   on the command line win.
//! - `--run-dir DIR` (any run command): a self-describing run directory — `manifest.json` with the
//!   command, the fully resolved arguments, the version, seed, setup, status (with the error of
//!   a failed run) and elapsed time, plus a copy of the command's output (or the output itself
//!   when `--out` is not given) and figures drawn from it under `figures/` (SVG + PNG; see
//!   `activetouch_experiments::run_figures`), which the manifest lists.
//!
//! Both are global options: before the subcommand or after it. `--setup` on a command that
//! reads no setup (`simulate`, `vision`, …) is an error, not ignored. A run directory holds one
//! run: a directory that already has a manifest is refused (but `collect`, which resumes there).

use activetouch_experiments::run_figures;
use activetouch_workflow::setup::SensorKind;
use activetouch_workflow::{RunDir, Setup};
use anyhow::{bail, Context, Result};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

const SETUP_COMMANDS: [&str; 5] = ["train", "likelihood", "validate", "follow", "manipulate"];

/// Arguments after `--setup` / `--run-dir` expansion.
pub struct Expanded {
    pub argv: Vec<OsString>,
    pub run_dir: Option<PathBuf>,
    pub command: String,
    pub setup: Option<(PathBuf, Setup)>,
    /// `--out` of the command, when it has one.
    pub out: Option<PathBuf>,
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
        });
    };
    let command = args[sub].clone();
    // `--run-dir` and `--setup` are global: before the subcommand or after it.
    let run_dir = take_option(&mut args, 1, "--run-dir")?.map(PathBuf::from);
    let setup_path = take_option(&mut args, 1, "--setup")?;
    let sub = subcommand_index(&args).expect("only options were removed");
    let mut setup = None;
    match setup_path {
        Some(path) if SETUP_COMMANDS.contains(&command.as_str()) => {
            let path = PathBuf::from(path);
            let loaded = Setup::load(&path)?;
            let injected = injected_flags(&loaded, &command, &args[sub + 1..])
                .with_context(|| format!("{}: [{command}]", path.display()))?;
            args.splice(sub + 1..sub + 1, injected);
            setup = Some((path, loaded));
        }
        // collect's own `--setup`, wherever it was given, goes back right after the subcommand
        Some(path) if command == "collect" => {
            args.splice(sub + 1..sub + 1, ["--setup".to_string(), path]);
        }
        Some(_) => bail!(
            "--setup applies to {} and collect, not to `{command}`",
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
    let out = find_option(&args[sub + 1..], "--out").map(PathBuf::from);
    Ok(Expanded {
        argv: args.into_iter().map(OsString::from).collect(),
        run_dir,
        command,
        setup,
        out,
    })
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

/// Flags the setup contributes, skipping any the user gave explicitly.
fn injected_flags(setup: &Setup, command: &str, user: &[String]) -> Result<Vec<String>> {
    let given = |flag: &str| {
        user.iter()
            .any(|a| a == flag || a.starts_with(&format!("{flag}=")))
    };
    let mut out = Vec::new();
    if let Some(table) = setup.command_table(command) {
        for (key, value) in table {
            let flag = format!("--{}", key.replace('_', "-"));
            if given(&flag) {
                continue;
            }
            match value {
                toml::Value::Boolean(true) => out.push(flag),
                toml::Value::Boolean(false) => {}
                toml::Value::String(s) => out.extend([flag, s.clone()]),
                toml::Value::Integer(n) => out.extend([flag, n.to_string()]),
                toml::Value::Float(x) => out.extend([flag, x.to_string()]),
                toml::Value::Array(items) => {
                    let parts: Result<Vec<String>> = items
                        .iter()
                        .map(|v| match v {
                            toml::Value::String(s) => Ok(s.clone()),
                            toml::Value::Integer(n) => Ok(n.to_string()),
                            toml::Value::Float(x) => Ok(x.to_string()),
                            other => {
                                bail!("`{key}`: list items must be numbers or strings, not {other}")
                            }
                        })
                        .collect();
                    out.extend([flag, parts?.join(",")]);
                }
                other => bail!("`{key}` = {other}: expected a string, number, boolean or list"),
            }
        }
    }
    if matches!(command, "validate" | "follow" | "manipulate") && !given("--seed") {
        out.extend(["--seed".to_string(), setup.seed.to_string()]);
    }
    if matches!(command, "follow" | "manipulate") && !given("--robot") {
        // validated: hardware robots have an address
        let robot = setup.robot.url().unwrap_or_else(|| "sim".to_string());
        out.extend(["--robot".to_string(), robot]);
    }
    if command == "follow" && !given("--sensor") && !given("--sensor-device") {
        // The setup's sensor: simulated by kind, or a real device of the same paper's kind.
        let kind = setup.sensor.kind.simulated();
        if kind == SensorKind::TactipRoller {
            bail!("the setup's sensor is the roller TacTip, which `manipulate` uses; `follow` needs an edge sensor")
        }
        let device = setup
            .sensor
            .device
            .as_ref()
            .filter(|_| setup.sensor.kind.is_hardware());
        out.extend(["--sensor".to_string(), kind.name().to_string()]);
        if let Some(device) = device {
            out.extend(["--sensor-device".to_string(), device.clone()]);
            if let Some(n) = setup.sensor.elements {
                out.extend(["--sensor-elements".to_string(), n.to_string()]);
            }
        }
    }
    Ok(out)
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
        let command = std::fs::read(&previous)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .and_then(|m| m["command"].as_str().map(str::to_string))
            .unwrap_or_else(|| "?".into());
        bail!(
            "--run-dir {}: it already holds a run (`{command}`, see its manifest.json); give a \
             new directory, or remove that one to run again",
            dir.display()
        );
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
    let status = if result.is_ok() { "ok" } else { "failed" };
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
        let data = (expanded.command == "train")
            .then(|| find_option(&string_args(expanded), "--data").map(PathBuf::from))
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
        let out = expanded.out.as_ref().filter(|_| result.is_ok())?;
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
