//! `--record FILE` of `follow`, `manipulate` and `collect`: the run as an MCAP recording
//! (`activetouch_ros`), written live by wrappers around the rig's devices and perceiver, then
//! completed from the run log the command writes, so it holds everything the JSON log holds.
//! A run that fails mid-way still finishes its recording: the taps so far and the log with
//! status `failed`.

use super::exit::{failure, ExitKind};
use activetouch_control::{BayesPerceiver, DecisionRecord, FollowStep, Perceiver};
use activetouch_devices::{Robot, TactileSensor};
use activetouch_rig::RunWrappers;
use activetouch_ros::RunRecorder;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// A run's recording, and the wrappers that feed it.
#[derive(Clone)]
pub struct Recording {
    recorder: RunRecorder,
    path: PathBuf,
}

impl Recording {
    /// Creates the MCAP file (its directory too); `out` is the command's JSON output, which the
    /// recording may not overwrite.
    pub fn create(path: &Path, out: Option<&Path>) -> Result<Self> {
        if let Some(out) = out {
            super::refuse_same_path("--record", path, &[("--out", out)])?;
        }
        super::warn_on_extension("--record", path, &["mcap"], "an MCAP recording");
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                failure(
                    ExitKind::BadInput,
                    format!(
                        "--record {}: creating {}: {e}",
                        path.display(),
                        dir.display()
                    ),
                )
            })?;
        }
        let recorder = RunRecorder::create(path)
            .map_err(|e| failure(ExitKind::BadInput, format!("--record: {e}")))?;
        Ok(Self {
            recorder,
            path: path.to_path_buf(),
        })
    }

    /// Completes the recording from the run log `log` (the value the command writes as JSON)
    /// and closes it. An error here does not change how the run ended: it is printed.
    pub fn finish(&self, command: &str, log: &serde_json::Value) {
        let live_taps = self.recorder.taps_recorded();
        self.report(live_taps, self.recorder.finish(command, log));
    }

    /// [`finish`](Self::finish) from `log` (the command's run log) on the recording's writer
    /// thread while `meanwhile` runs (the command writing that log as JSON), then waits for the
    /// file to be closed; returns what `meanwhile` returned.
    pub fn finish_while<T: serde::Serialize + Send + Sync + 'static, R>(
        &self,
        command: &str,
        log: &std::sync::Arc<T>,
        meanwhile: impl FnOnce() -> R,
    ) -> R {
        let live_taps = self.recorder.taps_recorded();
        let finishing = self
            .recorder
            .finish_in_background(command, std::sync::Arc::clone(log));
        let result = meanwhile();
        self.report(live_taps, finishing.wait());
        result
    }

    fn report(&self, live_taps: usize, finished: Result<(), activetouch_ros::RecordError>) {
        match finished {
            Ok(()) if live_taps > 0 => {
                eprintln!("recorded {live_taps} taps in {}", self.path.display())
            }
            Ok(()) => eprintln!("recorded the run log in {}", self.path.display()),
            Err(e) => eprintln!("warning: --record {}: {e}", self.path.display()),
        }
    }

    /// Closes a recording whose command failed before it had a run log: what was recorded live
    /// is kept, with the status `failed` and the error.
    pub fn abandon(&self, command: &str, error: &anyhow::Error) {
        let log = serde_json::json!({
            "status": "failed",
            "reason": "the run did not finish",
            "error": super::error_report(error),
        });
        self.finish(command, &log);
    }
}

impl RunWrappers for Recording {
    fn robot(&self, robot: Box<dyn Robot + Send>) -> Box<dyn Robot + Send> {
        Box::new(self.recorder.robot(robot))
    }
    fn sensor(&self, sensor: Box<dyn TactileSensor>) -> Box<dyn TactileSensor> {
        Box::new(self.recorder.sensor(sensor))
    }
    fn perceiver(&self, perceiver: BayesPerceiver) -> Box<dyn Perceiver> {
        Box::new(self.recorder.perceiver(perceiver))
    }
    fn follow_step(&self, step: &FollowStep, decision: Option<&DecisionRecord>) {
        self.recorder.follow_step(step, decision)
    }
}
