//! Progress of long work (a dataset, a collection, a follow run), shown the way the output
//! stream allows: on a terminal an `indicatif` bar with the count, rate and ETA; off a terminal
//! (piped, redirected, CI logs) one plain status line every few seconds, with no escape codes.
//!
//! ```
//! use activetouch_workflow::progress::{Progress, Reporter};
//! let progress = Reporter::stderr("simulate dataset", Some(100), "taps");
//! for _ in 0..100 {
//!     progress.inc(1); // from any thread
//! }
//! progress.finish();
//! ```
//!
//! Library code that should not depend on how progress is shown takes a `&dyn Progress`.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Environment variable: seconds between status lines off a terminal (default 5).
pub const INTERVAL_ENV: &str = "ACTIVETOUCH_PROGRESS_S";
const DEFAULT_INTERVAL: Duration = Duration::from_secs(5);
const UNKNOWN: u64 = u64::MAX;
const QUIET_BELOW: Duration = Duration::from_secs(2);

/// Set by [`set_quiet`]: [`Reporter::stderr`] then shows nothing.
static QUIET: AtomicBool = AtomicBool::new(false);

/// Turns every later [`Reporter::stderr`] of the process silent (the CLI's `--quiet`).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// Something that reports how far work has got; callable from any thread.
pub trait Progress: Send + Sync {
    /// `n` more units done.
    fn inc(&self, n: u64);
    /// What is being done now (e.g. "experiment 3/9: exploration fig 10", "turned 120°").
    fn set_message(&self, message: &str);
}

/// A [`Progress`] that shows nothing.
pub struct Silent;

impl Progress for Silent {
    fn inc(&self, _: u64) {}
    fn set_message(&self, _: &str) {}
}

/// Shows progress on a terminal bar or as periodic status lines.
pub struct Reporter {
    state: Arc<State>,
    bar: Option<indicatif::ProgressBar>,
    /// Off a terminal: the thread that prints a status line while no work is counted (a long
    /// phase such as training a model still shows that it is alive).
    ticker: Option<Ticker>,
}

/// What the status lines are made of; shared with the ticker thread.
struct State {
    label: String,
    unit: String,
    /// `UNKNOWN` until known.
    total: AtomicU64,
    started: Instant,
    lines: Option<Mutex<Lines>>,
}

struct Lines {
    out: Box<dyn Write + Send>,
    interval: Duration,
    last: Instant,
    done: u64,
    message: String,
    printed: bool,
}

struct Ticker {
    /// `true` once the reporter is finished or dropped.
    stop: Arc<(Mutex<bool>, Condvar)>,
    thread: std::thread::JoinHandle<()>,
}

impl Reporter {
    /// Progress on stderr: a bar when stderr is a terminal, else a line every
    /// [`INTERVAL_ENV`] seconds (5 by default), also while no unit is done. Nothing at all
    /// after [`set_quiet`]. `total` is the number of `unit`s, if known.
    pub fn stderr(label: &str, total: Option<u64>, unit: &str) -> Self {
        if QUIET.load(Ordering::Relaxed) {
            return Self::new(label, total, unit, None, None);
        }
        if std::io::stderr().is_terminal() {
            let bar = match total {
                Some(total) => indicatif::ProgressBar::new(total),
                None => indicatif::ProgressBar::new_spinner(),
            };
            let template = match total {
                Some(_) => format!(
                    "{label} [{{bar:30}}] {{pos}}/{{len}} {unit} · {{per_sec}} · ETA {{eta}} {{msg}}"
                ),
                None => format!("{label} {{spinner}} {{pos}} {unit} · {{elapsed}} {{msg}}"),
            };
            if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.enable_steady_tick(Duration::from_millis(200));
            return Self::new(label, total, unit, Some(bar), None);
        }
        let interval = std::env::var(INTERVAL_ENV)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map_or(DEFAULT_INTERVAL, Duration::from_secs_f64);
        Self::lines(label, total, unit, interval, Box::new(std::io::stderr())).ticking()
    }

    /// Status lines also while no unit is done (every `interval` of [`Reporter::lines`]).
    pub fn ticking(mut self) -> Self {
        if let (Some(lines), None) = (&self.state.lines, &self.ticker) {
            let interval = lines.lock().unwrap_or_else(|e| e.into_inner()).interval;
            self.ticker = Some(Ticker::start(&self.state, interval));
        }
        self
    }

    /// Status lines to `out` at most every `interval` as work is counted, and a last one at
    /// [`Reporter::finish`] unless the work was done in under 2 s without a line.
    pub fn lines(
        label: &str,
        total: Option<u64>,
        unit: &str,
        interval: Duration,
        out: Box<dyn Write + Send>,
    ) -> Self {
        let lines = Lines {
            out,
            interval,
            last: Instant::now(),
            done: 0,
            message: String::new(),
            printed: false,
        };
        Self::new(label, total, unit, None, Some(Mutex::new(lines)))
    }

    fn new(
        label: &str,
        total: Option<u64>,
        unit: &str,
        bar: Option<indicatif::ProgressBar>,
        lines: Option<Mutex<Lines>>,
    ) -> Self {
        Self {
            state: Arc::new(State {
                label: label.to_string(),
                unit: unit.to_string(),
                total: AtomicU64::new(total.unwrap_or(UNKNOWN)),
                started: Instant::now(),
                lines,
            }),
            bar,
            ticker: None,
        }
    }

    /// Sets the total once it is known (a spinner becomes a bar with an ETA).
    pub fn set_length(&self, total: u64) {
        self.state.total.store(total, Ordering::Relaxed);
        if let Some(bar) = &self.bar {
            bar.set_length(total);
            let template = format!(
                "{} [{{bar:30}}] {{pos}}/{{len}} {} · {{per_sec}} · ETA {{eta}} {{msg}}",
                self.state.label, self.state.unit
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("=> "));
            }
        }
    }

    /// Ends the bar (leaving its last state) or prints the final status line.
    pub fn finish(&self) {
        if let Some(ticker) = &self.ticker {
            ticker.stop();
        }
        if let Some(bar) = &self.bar {
            bar.finish();
        }
        if let Some(lines) = &self.state.lines {
            let mut lines = lines.lock().unwrap_or_else(|e| e.into_inner());
            // Work that took less than this and printed nothing needs no summary line.
            if lines.printed || self.state.started.elapsed() >= QUIET_BELOW {
                let line = self.state.status_line(&lines, true);
                let _ = writeln!(lines.out, "{line}");
            }
        }
    }
}

impl Drop for Reporter {
    fn drop(&mut self) {
        if let Some(ticker) = self.ticker.take() {
            ticker.stop();
            let _ = ticker.thread.join();
        }
    }
}

impl Ticker {
    /// Wakes a few times per `interval` (at most every second, at least every 50 ms) and prints
    /// a line when none was printed for `interval`.
    fn start(state: &Arc<State>, interval: Duration) -> Self {
        let stop = Arc::new((Mutex::new(false), Condvar::new()));
        let period = (interval / 4).clamp(Duration::from_millis(50), Duration::from_secs(1));
        let (state, signal) = (Arc::clone(state), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            let (stopped, wake) = &*signal;
            let mut stopped = stopped.lock().unwrap_or_else(|e| e.into_inner());
            while !*stopped {
                stopped = wake
                    .wait_timeout(stopped, period)
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
                if !*stopped {
                    state.maybe_print();
                }
            }
        });
        Self { stop, thread }
    }

    fn stop(&self) {
        let (stopped, wake) = &*self.stop;
        *stopped.lock().unwrap_or_else(|e| e.into_inner()) = true;
        wake.notify_all();
    }
}

impl State {
    fn total(&self) -> Option<u64> {
        Some(self.total.load(Ordering::Relaxed)).filter(|&t| t != UNKNOWN)
    }

    /// `label: 120/1296 taps (9%), 35.2 taps/s, ETA 33 s — message`.
    fn status_line(&self, lines: &Lines, finished: bool) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = if elapsed > 0.0 {
            lines.done as f64 / elapsed
        } else {
            0.0
        };
        let mut line = format!("{}: {}", self.label, lines.done);
        if let Some(total) = self.total() {
            let percent = (100 * lines.done.min(total))
                .checked_div(total)
                .unwrap_or(100);
            line += &format!("/{total} {} ({percent}%)", self.unit);
        } else {
            line += &format!(" {}", self.unit);
        }
        // No rate before the first unit; slow work (papers, stages) per minute.
        if lines.done > 0 && rate < 0.1 {
            line += &format!(", {:.1} {}/min", rate * 60.0, self.unit);
        } else if lines.done > 0 {
            line += &format!(", {:.1} {}/s", rate, self.unit);
        }
        if finished {
            line += &format!(", done in {}", human_duration(elapsed));
        } else if let Some(total) = self.total() {
            if rate > 0.0 && total > lines.done {
                let eta = (total - lines.done) as f64 / rate;
                line += &format!(", ETA {}", human_duration(eta));
            } else {
                line += &format!(", {} so far", human_duration(elapsed));
            }
        } else {
            line += &format!(", {} so far", human_duration(elapsed));
        }
        if !lines.message.is_empty() {
            line += &format!(" — {}", lines.message);
        }
        line
    }

    /// Locks the lines and prints one if `interval` has passed since the last.
    fn maybe_print(&self) {
        if let Some(lines) = &self.lines {
            let mut lines = lines.lock().unwrap_or_else(|e| e.into_inner());
            self.print_if_due(&mut lines);
        }
    }

    fn print_if_due(&self, lines: &mut Lines) {
        if lines.last.elapsed() >= lines.interval {
            lines.last = Instant::now();
            lines.printed = true;
            let line = self.status_line(lines, false);
            let _ = writeln!(lines.out, "{line}");
            let _ = lines.out.flush();
        }
    }
}

impl Progress for Reporter {
    fn inc(&self, n: u64) {
        if let Some(bar) = &self.bar {
            bar.inc(n);
        }
        if let Some(lines) = &self.state.lines {
            let mut lines = lines.lock().unwrap_or_else(|e| e.into_inner());
            lines.done += n;
            self.state.print_if_due(&mut lines);
        }
    }

    fn set_message(&self, message: &str) {
        if let Some(bar) = &self.bar {
            bar.set_message(message.to_string());
        }
        if let Some(lines) = &self.state.lines {
            let mut lines = lines.lock().unwrap_or_else(|e| e.into_inner());
            lines.message = message.to_string();
            self.state.print_if_due(&mut lines);
        }
    }
}

/// `42 s`, `3 min 05 s`, `1 h 02 min`.
fn human_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn off_a_terminal_status_lines_count_and_end_with_the_total() {
        let out = Shared::default();
        let progress = Reporter::lines(
            "simulate dataset",
            Some(4),
            "taps",
            Duration::ZERO,
            Box::new(out.clone()),
        );
        for _ in 0..4 {
            progress.inc(1);
        }
        progress.finish();
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5, "{text}");
        assert!(
            lines[0].starts_with("simulate dataset: 1/4 taps (25%)"),
            "{text}"
        );
        assert!(
            lines[4].starts_with("simulate dataset: 4/4 taps (100%)"),
            "{text}"
        );
        assert!(lines[4].contains("done in"), "{text}");
        assert!(!text.contains('\x1b'), "no escape codes: {text:?}");
    }

    #[test]
    fn quick_work_prints_nothing_and_messages_show_in_the_line() {
        let out = Shared::default();
        let quick = Reporter::lines(
            "collect",
            None,
            "taps",
            Duration::from_secs(3600),
            Box::new(out.clone()),
        );
        quick.inc(10);
        quick.finish();
        assert!(out.0.lock().unwrap().is_empty());
        let progress = Reporter::lines(
            "collect",
            None,
            "taps",
            Duration::ZERO,
            Box::new(out.clone()),
        );
        progress.inc(10);
        progress.set_message("location 3");
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        assert!(text.starts_with("collect: 10 taps"), "{text}");
        assert!(
            text.lines().last().unwrap().ends_with("— location 3"),
            "{text}"
        );
    }

    #[test]
    fn a_ticking_reporter_prints_while_no_work_is_counted() {
        let out = Shared::default();
        let progress = Reporter::lines(
            "follow",
            None,
            "taps",
            Duration::from_millis(10),
            Box::new(out.clone()),
        )
        .ticking();
        progress.set_message("training the edge model");
        // Wait (without timing anything) until the ticker has printed twice.
        let deadline = Instant::now() + Duration::from_secs(60);
        let count = || {
            String::from_utf8(out.0.lock().unwrap().clone())
                .unwrap()
                .lines()
                .count()
        };
        while count() < 2 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        progress.finish();
        drop(progress);
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines.len() >= 3, "{text}");
        assert!(
            lines[0].starts_with("follow: 0 taps")
                && lines[0].ends_with("— training the edge model"),
            "{text}"
        );
        assert!(!lines[0].contains("taps/"), "no rate before a tap: {text}");
        assert!(lines.last().unwrap().contains("done in"), "{text}");
        // finished: the ticker has stopped and prints nothing more
        let after = text.len();
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(out.0.lock().unwrap().len(), after);
    }

    #[test]
    fn durations_read_as_a_person_would_write_them() {
        assert_eq!(human_duration(42.4), "42 s");
        assert_eq!(human_duration(185.0), "3 min 05 s");
        assert_eq!(human_duration(3720.0), "1 h 02 min");
    }
}
