//! The library's one error type. The C ABI maps each variant to an `AeroStatus`.

use std::path::Path;

/// Everything that can go wrong inside aero.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A caller-supplied value is out of range, inconsistent or not finite.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A file could not be opened, read or written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// A file was read but its content is not what it must be (corrupt, truncated, wrong kind).
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    /// A feature that is compiled out, or an external runtime that is missing.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A computation produced NaN or infinity (for example, training diverged).
    #[error("numerical error: {0}")]
    Numerical(String),
    /// Work was stopped on request (callback, Ctrl-C); state up to that point is kept.
    #[error("cancelled: {0}")]
    Cancelled(String),
    /// A large allocation failed; nothing was changed.
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// The handle is in use by another call (a nested call from a callback, or another
    /// thread); nothing was changed.
    #[error("busy: {0}")]
    Busy(String),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidArgument`] from anything printable.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::InvalidArgument(message.into())
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: &Path, err: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.display().to_string(),
            message: err.to_string(),
        }
    }

    /// An [`Error::Format`] for `path`.
    pub fn format(path: &Path, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}
