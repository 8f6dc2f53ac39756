/// Everything that can go wrong in the perception core. Messages name the offending field,
/// class or file so that a user can fix the input.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    #[error("invalid tap: {0}")]
    InvalidTap(String),
    #[error("invalid class grid: {0}")]
    InvalidGrid(String),
    #[error("invalid dataset: {0}")]
    InvalidDataset(String),
    #[error("invalid model: {0}")]
    InvalidModel(String),
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    #[error("{path}: {reason}")]
    File { path: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}
