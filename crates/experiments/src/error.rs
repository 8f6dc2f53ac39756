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
