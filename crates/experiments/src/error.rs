/// Why an experiment could not run or write its results.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Control(#[from] activetouch_control::ControlError),
    #[error(transparent)]
    Perception(#[from] activetouch_perception::PerceptionError),
    #[error(transparent)]
    Sim(#[from] activetouch_sim::SimError),
    #[error(transparent)]
    Geometry(#[from] activetouch_sim::GeometryError),
    #[error(transparent)]
    Device(#[from] activetouch_devices::DeviceError),
    /// A run of the simulated rig (edge following, manipulation, the visual prior) failed for
    /// a reason none of the variants above names.
    #[error(transparent)]
    Rig(activetouch_rig::RigError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("plot {path}: {reason}")]
    Plot { path: String, reason: String },
    #[error("{0}")]
    Other(String),
}

/// A rig error as the experiment error of the same cause (control, perception, sim, geometry),
/// so that callers match on one vocabulary.
impl From<activetouch_rig::RigError> for ExperimentError {
    fn from(e: activetouch_rig::RigError) -> Self {
        use activetouch_rig::RigError as R;
        match e {
            R::Control(e) => ExperimentError::Control(e),
            R::Perception(e) => ExperimentError::Perception(e),
            R::Sim(e) => ExperimentError::Sim(e),
            R::Geometry(e) => ExperimentError::Geometry(e),
            R::Vision(m) => ExperimentError::Other(m),
            other => ExperimentError::Rig(other),
        }
    }
}
