//! The exit status of every command, in one table (documented in `docs/exit-codes.md`):
//!
//! | code | [`ExitKind`] | meaning |
//! |---|---|---|
//! | 0 | `Ok` | the command did what it was asked; a run closed its contour / completed |
//! | 1 | `Error` | any other failure (a bug, an I/O error writing an output, …) |
//! | 2 | `BadInput` | bad input: a flag, a setup file, a dataset, model, shape or frame refused |
//! | 3 | `RunLost` | the run completed but its outcome is not a success: contour lost, budget spent, never recovered |
//! | 4 | `DeviceFailure` | a robot, sensor, camera or link failed (before or during the run) |
//! | 5 | `Stopped` | stopped by Ctrl-C / SIGTERM between taps (the log of the taps so far is written) |
//!
//! clap's own usage errors exit with 2 as well, so "2" always means "fix the input". A command
//! says which kind its failure is by returning (or wrapping) a [`Failure`]; an error without one
//! in its chain exits with 1.

// Not every kind is produced by every build of the commands yet.
#![allow(dead_code)]

use std::fmt;

/// What kind of failure ended a command; its discriminant is the process exit status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ExitKind {
    Ok = 0,
    Error = 1,
    BadInput = 2,
    RunLost = 3,
    DeviceFailure = 4,
    Stopped = 5,
}

impl ExitKind {
    /// The process exit status.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The word the run manifest's `status` uses for this outcome.
    pub fn status(self) -> &'static str {
        match self {
            ExitKind::Ok => "ok",
            ExitKind::Error => "failed",
            ExitKind::BadInput => "bad-input",
            ExitKind::RunLost => "lost",
            ExitKind::DeviceFailure => "device-failure",
            ExitKind::Stopped => "stopped",
        }
    }
}

/// An error that carries the exit status the command should end with.
#[derive(Debug)]
pub struct Failure {
    pub kind: ExitKind,
    pub message: String,
    /// The error this one classifies, kept as its cause.
    pub source: Option<anyhow::Error>,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.as_ref().map(|source| source.as_ref())
    }
}

/// An error of the given kind.
pub fn failure(kind: ExitKind, message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Failure {
        kind,
        message: message.into(),
        source: None,
    })
}

/// The exit kind of an error: the outermost [`Failure`] in its chain (a `Failure` given as
/// `anyhow` context counts too); else the kind of the outermost library error in the chain that
/// [`library_kind`] knows (a refused dataset is bad input, a lost RAPID link a device failure);
/// else [`ExitKind::Error`].
pub fn exit_kind(error: &anyhow::Error) -> ExitKind {
    if let Some(failure) = error.downcast_ref::<Failure>().or_else(|| {
        error
            .chain()
            .find_map(|cause| cause.downcast_ref::<Failure>())
    }) {
        return failure.kind;
    }
    error
        .chain()
        .find_map(library_kind)
        .unwrap_or(ExitKind::Error)
}

/// The kind of one error of the library crates, by its type: the one place where the
/// libraries' errors are sorted into "fix the input" and "the device failed".
pub fn library_kind(error: &(dyn std::error::Error + 'static)) -> Option<ExitKind> {
    use activetouch_control::ControlError;
    use activetouch_devices::DeviceError;
    use activetouch_experiments::ExperimentError;
    use activetouch_hal::HalError;
    use activetouch_perception::PerceptionError;
    use activetouch_sim::{GeometryError, SimError};
    use activetouch_vision::VisionError;
    use activetouch_workflow::{CollectError, JournalError, SetupError};

    fn device(error: &DeviceError) -> ExitKind {
        match error {
            DeviceError::InvalidArgument { .. } => ExitKind::BadInput,
            _ => ExitKind::DeviceFailure,
        }
    }
    fn control(error: &ControlError) -> ExitKind {
        match error {
            ControlError::Device(e) => device(e),
            ControlError::Perception(_) | ControlError::InvalidConfig(_) => ExitKind::BadInput,
            ControlError::Interrupted { source, .. } => control(source),
        }
    }
    fn hal(error: &HalError) -> ExitKind {
        match error {
            HalError::Device(e) => device(e),
            HalError::PinLost { .. } => ExitKind::DeviceFailure,
            _ => ExitKind::BadInput,
        }
    }
    /// A journal on disk that is not one, is corrupt or belongs to another setup is a file the
    /// user must move away: bad input. Failing to read or append is an I/O error.
    fn journal_kind(error: &JournalError) -> ExitKind {
        match error {
            JournalError::Mismatch { .. }
            | JournalError::NotAJournal { .. }
            | JournalError::Corrupt { .. } => ExitKind::BadInput,
            _ => ExitKind::Error,
        }
    }
    if let Some(e) = error.downcast_ref::<PerceptionError>() {
        return Some(match e {
            // Writing an output; reading a missing input is bad input.
            PerceptionError::Io { source, .. } if source.kind() != std::io::ErrorKind::NotFound => {
                ExitKind::Error
            }
            _ => ExitKind::BadInput,
        });
    }
    if let Some(e) = error.downcast_ref::<DeviceError>() {
        return Some(device(e));
    }
    if let Some(e) = error.downcast_ref::<ControlError>() {
        return Some(control(e));
    }
    if let Some(e) = error.downcast_ref::<HalError>() {
        return Some(hal(e));
    }
    if error.is::<VisionError>()
        || error.is::<GeometryError>()
        || error.is::<SimError>()
        || error.is::<SetupError>()
        || error.is::<activetouch_sim::kinect::KinectError>()
    {
        return Some(ExitKind::BadInput);
    }
    if let Some(e) = error.downcast_ref::<CollectError>() {
        return Some(match e {
            CollectError::Device { source, .. } => device(source),
            CollectError::Perception(_) => ExitKind::BadInput,
            CollectError::Journal(journal) => journal_kind(journal),
            CollectError::Interrupted { .. } => ExitKind::Stopped,
            _ => ExitKind::Error,
        });
    }
    if let Some(journal) = error.downcast_ref::<JournalError>() {
        return Some(journal_kind(journal));
    }
    if let Some(e) = error.downcast_ref::<ExperimentError>() {
        return match e {
            ExperimentError::Control(e) => Some(control(e)),
            ExperimentError::Device(e) => Some(device(e)),
            ExperimentError::Perception(_)
            | ExperimentError::Sim(_)
            | ExperimentError::Geometry(_) => Some(ExitKind::BadInput),
            _ => None,
        };
    }
    if let Some(activetouch_abb::VirtualControllerError::Address { .. }) =
        error.downcast_ref::<activetouch_abb::VirtualControllerError>()
    {
        return Some(ExitKind::BadInput);
    }
    None
}

/// Extension for `Result`s: mark any error as being of `kind`, keeping its message and causes.
pub trait WithExitKind<T> {
    fn exit_kind(self, kind: ExitKind) -> anyhow::Result<T>;
}

impl<T, E> WithExitKind<T> for Result<T, E>
where
    E: Into<anyhow::Error>,
{
    fn exit_kind(self, kind: ExitKind) -> anyhow::Result<T> {
        self.map_err(|error| {
            let error: anyhow::Error = error.into();
            let message = super::error_report(&error);
            anyhow::Error::new(Failure {
                kind,
                message,
                source: Some(error),
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outermost_failure_decides_and_plain_errors_exit_1() {
        assert_eq!(exit_kind(&anyhow::anyhow!("plain")), ExitKind::Error);
        let lost = failure(ExitKind::RunLost, "contour lost after 12 decisions");
        assert_eq!(exit_kind(&lost), ExitKind::RunLost);
        let wrapped: anyhow::Result<()> =
            Err::<(), _>(anyhow::anyhow!("bad magic")).exit_kind(ExitKind::BadInput);
        let wrapped = wrapped.unwrap_err();
        assert_eq!(exit_kind(&wrapped), ExitKind::BadInput);
        assert_eq!(super::super::error_report(&wrapped), "bad magic");
        assert_eq!(ExitKind::DeviceFailure.code(), 4);
    }
}
