//! The one error type of the crate: every variant names the file (and line or key) at fault.

use std::path::PathBuf;

/// Why a figure or the report could not be produced.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A CSV file has a wrong header, a wrong number of fields or a non-numeric field.
    #[error("{path}, line {line}: {message}")]
    Csv { path: PathBuf, line: usize, message: String },
    /// `summary.json` is not valid JSON or not a JSON object.
    #[error("{path}, line {line}: {message}")]
    Json { path: PathBuf, line: usize, message: String },
    /// A `.vtu` file is not the ASCII UnstructuredGrid layout we read.
    #[error("{path}: {message}")]
    Vtu { path: PathBuf, message: String },
    /// plotters failed while drawing a figure.
    #[error("drawing {path}: {message}")]
    Draw { path: PathBuf, message: String },
    /// A PNG could not be encoded.
    #[error("encoding {path}: {message}")]
    Png { path: PathBuf, message: String },
    /// A caller handed in data that cannot be drawn (e.g. a triangle index out of range).
    #[error("{figure}: {message}")]
    BadInput { figure: String, message: String },
}

impl PlotError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        PlotError::Io { path: path.into(), source }
    }
}
