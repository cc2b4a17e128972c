//! Error types shared by every crate: file errors name the file, line and field.

use std::path::PathBuf;

/// A problem in an input file, located to a line and a field.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}:{}: field `{field}`: {message}", file.display(), line.map_or_else(|| "?".to_string(), |l| l.to_string()))]
pub struct FileError {
    pub file: PathBuf,
    /// 1-based line, when it could be located.
    pub line: Option<usize>,
    /// Dotted path of the offending field, e.g. `vehicle.mass` or `edges[3].to`.
    pub field: String,
    pub message: String,
}

#[derive(Debug, thiserror::Error)]
pub enum SkeinError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("zenoh: {0}")]
    Bus(String),
    #[error("wire: {0}")]
    Wire(String),
    #[error("{0}")]
    Other(String),
}
