use activetouch_devices::DeviceError;
use activetouch_perception::PerceptionError;

/// Why a control run could not start or had to stop abnormally.
///
/// Stopping because the edge was lost or the step budget ran out is *not* an error: those are
/// outcomes recorded in the run's status.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The robot or the sensor failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The perceptual model rejected a tap or a prior.
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    /// A configuration value makes no sense; the message names the field.
    #[error("invalid control configuration: {0}")]
    InvalidConfig(String),
    /// A device or the model failed while an edge-following run was under way: `run` holds
    /// everything recorded before the failure (status [`crate::RunStatus::Failed`], the error
    /// as its reason), so that it can still be written to a run log.
    #[error("{source} (after {} taps of the run)", run.steps.len())]
    Interrupted {
        source: Box<ControlError>,
        run: Box<crate::FollowRun>,
    },
}
