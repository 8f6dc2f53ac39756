//! Criterion benchmarks for the activetouch workspace; see `benches/` and `cargo xtask bench`.
//!
//! The helpers below are shared by the benches that report more than criterion's timings: each
//! writes its extra lines to `target/criterion/summary-extra.txt`, which `cargo xtask bench`
//! prints after its table.

use std::path::PathBuf;

/// `<target dir>/criterion/summary-extra.txt` (honours `CARGO_TARGET_DIR`).
pub fn summary_extra_path() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target")));
    target.join("criterion").join("summary-extra.txt")
}

/// Replaces the summary lines starting with `prefix` by `lines` (a rerun does not pile up old
/// lines). A write failure is printed, never fatal: the summary is a convenience.
pub fn write_summary_lines(prefix: &str, lines: &[String]) {
    let path = summary_extra_path();
    if let Some(dir) = path.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    let mut kept: Vec<String> = std::fs::read_to_string(&path)
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with(prefix))
        .map(str::to_string)
        .collect();
    kept.extend(lines.iter().cloned());
    if let Err(e) = std::fs::write(&path, kept.join("\n") + "\n") {
        eprintln!("could not write {}: {e}", path.display());
    }
}

/// Writes one summary line, replacing an earlier line of the same measurement (the text before
/// its first `:`).
pub fn write_summary_line(line: &str) {
    let key = line.split(':').next().unwrap_or(line);
    write_summary_lines(key, &[line.to_string()]);
}

/// CPU time the calling thread has used (ns), from the thread's CPU-time clock
/// (`CLOCK_THREAD_CPUTIME_ID`), which counts to the nanosecond, the running slice included —
/// unlike `/proc/thread-self/schedstat`, which some kernels advance only at scheduler ticks
/// (4 ms: ±16 µs on a batch of 256 taps). `None` where the clock is missing.
pub fn thread_cpu_ns() -> Option<u64> {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid out-pointer for the duration of the call.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (r == 0).then(|| t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64)
}
