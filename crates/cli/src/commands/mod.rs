//! One module per area of the command line.
pub mod abb;
pub mod control;
pub mod exit;
#[cfg(feature = "zenoh")]
pub mod node;
pub mod perception;
pub mod record;
pub mod run_config;
pub mod sensors;
pub mod simulate;
pub mod vision;
pub mod workflow;

/// `bail!` for bad input (a flag value, a file's content): returns a `BadInput` failure, so the
/// command exits with status 2.
macro_rules! bad_input {
    ($($arg:tt)*) => {
        return Err($crate::commands::exit::failure(
            $crate::commands::exit::ExitKind::BadInput,
            format!($($arg)*),
        ))
    };
}
pub(crate) use bad_input;

/// Refuses to write `output` when it is one of `inputs` (compared after canonicalisation, so a
/// symlink or a `./` prefix does not hide it): an output never overwrites the command's input.
/// `flag` names the output flag in the message (e.g. `--out`). An output that does not exist
/// yet cannot be an input; its parent directory is canonicalised instead.
pub fn refuse_same_path(
    flag: &str,
    output: &std::path::Path,
    inputs: &[(&str, &std::path::Path)],
) -> anyhow::Result<()> {
    let Some(out) = canonical_output(output) else {
        return Ok(());
    };
    for (input_flag, input) in inputs {
        if std::fs::canonicalize(input).is_ok_and(|input| input == out) {
            return Err(exit::failure(
                exit::ExitKind::BadInput,
                format!(
                    "{flag} {} is the same file as {input_flag} {}: choose another output path \
                     (the input would be overwritten)",
                    output.display(),
                    input.display()
                ),
            ));
        }
    }
    Ok(())
}

/// The canonical path `output` would have: itself when it exists, else its canonical parent
/// joined with its file name; `None` when neither can be resolved (nothing to compare).
fn canonical_output(output: &std::path::Path) -> Option<std::path::PathBuf> {
    if let Ok(path) = std::fs::canonicalize(output) {
        return Some(path);
    }
    let name = output.file_name()?;
    let parent = match output.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => std::path::Path::new("."),
    };
    std::fs::canonicalize(parent).ok().map(|p| p.join(name))
}

/// Warns on stderr when `output`'s extension is not one of `extensions` (the format is written
/// whatever the name, so this is only a warning): `what` names the format, e.g. "a .npz archive".
pub fn warn_on_extension(flag: &str, output: &std::path::Path, extensions: &[&str], what: &str) {
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !ext.is_some_and(|ext| extensions.contains(&ext.as_str())) {
        let wanted: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
        eprintln!(
            "warning: {flag} {}: the file is written as {what}; its name does not end in {}",
            output.display(),
            wanted.join(" or ")
        );
    }
}

/// Writes an output file atomically (see `activetouch_perception::atomic`): a failed write
/// leaves the previous file; errors name the path.
pub fn write_output(path: &std::path::Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    use anyhow::Context;
    activetouch_perception::atomic::write_bytes(path, bytes.as_ref())
        .with_context(|| format!("writing {}", path.display()))
}

/// A flag that Ctrl-C (SIGINT) or SIGTERM raises, for runs that stop cleanly between taps. A
/// second signal while the flag is up ends the process at once (exit status 1), for a device
/// call that does not come back.
pub fn stop_on_signal() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use anyhow::Context;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Registered first, so it sees the flag as the previous signal left it.
        signal_hook::flag::register_conditional_shutdown(signal, 1, stop.clone())
            .context("could not install the Ctrl-C handler")?;
        signal_hook::flag::register(signal, stop.clone())
            .context("could not install the Ctrl-C handler")?;
    }
    Ok(stop)
}

/// The error and its causes on one line, `outer: cause: …`, leaving out a cause whose message the
/// line already holds — most of this workspace's errors quote their source in their own message
/// (so that `to_string()` alone is complete), and `{:#}` would print it twice.
pub fn error_report(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let message = cause.to_string();
        if line.contains(&message) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&message);
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_is_never_an_output_even_through_a_symlink() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("x.npz");
        std::fs::write(&data, b"data").unwrap();
        let link = dir.path().join("link.npz");
        std::os::unix::fs::symlink(&data, &link).unwrap();
        let same = refuse_same_path("--out", &link, &[("--data", &data)]).unwrap_err();
        assert_eq!(exit::exit_kind(&same), exit::ExitKind::BadInput);
        assert!(
            error_report(&same).contains("same file as --data"),
            "{same}"
        );
        let dotted = dir.path().join(".").join("x.npz");
        assert!(refuse_same_path("--out", &dotted, &[("--data", &data)]).is_err());
        let fresh = dir.path().join("new.npz");
        refuse_same_path("--out", &fresh, &[("--data", &data)]).unwrap();
        refuse_same_path("--out", &data, &[("--data", &fresh)]).unwrap();
    }

    #[test]
    fn causes_already_quoted_are_left_out() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let quoted = anyhow::Error::new(io).context("/x/y.npz: No such file");
        assert_eq!(error_report(&quoted), "/x/y.npz: No such file");
        let plain = anyhow::anyhow!("bad magic").context("loading the model");
        assert_eq!(error_report(&plain), "loading the model: bad magic");
    }
}
