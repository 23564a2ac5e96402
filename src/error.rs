//! The library's one error type. The C ABI maps each variant to an `AeroStatus`.

use std::path::Path;

/// Everything that can go wrong inside aero.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A caller-supplied value is out of range, inconsistent or not finite.
    #[error("invalid argument: {0}")]
    InvalidArgument(Invalid),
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

/// What an [`Error::InvalidArgument`] says, and which settings are at fault when the input
/// was a setting, so that a front end can name its own flag or field for them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Invalid {
    /// What is wrong, for people.
    pub message: String,
    /// The settings at fault, as the field names of the struct that holds them
    /// (`lattice_reynolds` of `TunnelDef`; `heldout.seeds`, a table's field, of a design
    /// configuration); empty when the input was not a setting.
    pub fields: Vec<&'static str>,
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidArgument`] from anything printable.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::InvalidArgument(Invalid {
            message: message.into(),
            fields: Vec::new(),
        })
    }

    /// This error naming the setting `field` as the one at fault when it is an
    /// [`Error::InvalidArgument`]; any other error unchanged.
    pub fn with_field(self, field: &'static str) -> Self {
        self.with_fields(&[field])
    }

    /// [`Self::with_field`] for settings `fields` that do not fit together.
    pub fn with_fields(self, fields: &[&'static str]) -> Self {
        match self {
            Error::InvalidArgument(Invalid { message, .. }) => Error::InvalidArgument(Invalid {
                message,
                fields: fields.to_vec(),
            }),
            other => other,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_invalid_arguments_name_fields() {
        let e = Error::invalid("lattice_speed must be small").with_field("lattice_speed");
        assert!(matches!(&e, Error::InvalidArgument(i) if i.fields == ["lattice_speed"]));
        assert_eq!(
            e.to_string(),
            "invalid argument: lattice_speed must be small"
        );
        let e = Error::Numerical("NaN".into()).with_field("lattice_speed");
        assert!(matches!(e, Error::Numerical(_)));
    }
}
