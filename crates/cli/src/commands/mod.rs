//! One module per area of the command line.
pub mod abb;
pub mod control;
pub mod exit;
pub mod perception;
pub mod run_config;
pub mod sensors;
pub mod simulate;
pub mod vision;
pub mod workflow;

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
    fn causes_already_quoted_are_left_out() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let quoted = anyhow::Error::new(io).context("/x/y.npz: No such file");
        assert_eq!(error_report(&quoted), "/x/y.npz: No such file");
        let plain = anyhow::anyhow!("bad magic").context("loading the model");
        assert_eq!(error_report(&plain), "loading the model: bad magic");
    }
}
