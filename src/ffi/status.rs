//! Status codes, the one mapping from [`crate::Error`] to them, and their names.

use std::ffi::{c_char, CStr};

use crate::Error;

/// Result of a C API call: `AERO_OK` (0) or one of the `AERO_ERROR_*` codes. A plain
/// integer, so any value coming back from C is well defined.
pub type AeroStatus = u32;

// The codes are the values of `AeroStatus`, declared as plain `u32` (the same type) so that
// cbindgen lists them at the top of the header, before the structs.

/// Success.
pub const AERO_OK: u32 = 0;
/// A value is out of range, inconsistent, not finite, or not valid UTF-8.
pub const AERO_ERROR_INVALID_ARGUMENT: u32 = 1;
/// A required pointer argument is NULL.
pub const AERO_ERROR_NULL_POINTER: u32 = 2;
/// An output buffer is shorter than the data to be written.
pub const AERO_ERROR_BUFFER_TOO_SMALL: u32 = 3;
/// A file could not be opened, read or written.
pub const AERO_ERROR_IO: u32 = 4;
/// A file was read but its content is not what it must be.
pub const AERO_ERROR_FORMAT: u32 = 5;
/// A feature that is compiled out, or an external runtime that is missing.
pub const AERO_ERROR_UNSUPPORTED: u32 = 6;
/// A computation produced NaN or infinity.
pub const AERO_ERROR_NUMERICAL: u32 = 7;
/// Work was stopped on request (for example by a progress callback).
pub const AERO_ERROR_CANCELLED: u32 = 8;
/// A definition struct did not come from its `aero_*_def_default()` function.
pub const AERO_ERROR_UNINITIALIZED: u32 = 9;
/// A bug inside the library was caught at the boundary; the handle involved should be freed.
pub const AERO_ERROR_PANIC: u32 = 10;
/// A large allocation failed (the request was too big for this machine); nothing changed.
pub const AERO_ERROR_OUT_OF_MEMORY: u32 = 11;
/// The handle is in use: a call that changes it was made from inside one of its own
/// callbacks, or while another thread uses it. Nothing changed; retry once it is free.
pub const AERO_ERROR_BUSY: u32 = 12;

/// A failed call as the C API reports it: a status and the detail for `aero_last_error()`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Failure {
    pub status: AeroStatus,
    pub message: String,
}

impl Failure {
    /// A failure with `status` and `message`.
    pub fn new(status: AeroStatus, message: impl Into<String>) -> Self {
        Failure {
            status,
            message: message.into(),
        }
    }
    /// `AERO_ERROR_INVALID_ARGUMENT`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Failure::new(AERO_ERROR_INVALID_ARGUMENT, message)
    }
    /// `AERO_ERROR_NULL_POINTER` for the argument called `name`.
    pub fn null(name: &str) -> Self {
        Failure::new(AERO_ERROR_NULL_POINTER, format!("`{name}` is NULL"))
    }
    /// `AERO_ERROR_BUFFER_TOO_SMALL`: `name` holds `len` elements, `needed` are required.
    pub fn buffer_too_small(name: &str, len: usize, needed: usize) -> Self {
        Failure::new(
            AERO_ERROR_BUFFER_TOO_SMALL,
            format!("`{name}` holds {len} elements, {needed} are needed"),
        )
    }
}

impl From<Error> for Failure {
    fn from(err: Error) -> Self {
        let status = match &err {
            Error::InvalidArgument(_) => AERO_ERROR_INVALID_ARGUMENT,
            Error::Io { .. } => AERO_ERROR_IO,
            Error::Format { .. } => AERO_ERROR_FORMAT,
            Error::Unsupported(_) => AERO_ERROR_UNSUPPORTED,
            Error::Numerical(_) => AERO_ERROR_NUMERICAL,
            Error::Cancelled(_) => AERO_ERROR_CANCELLED,
            Error::OutOfMemory(_) => AERO_ERROR_OUT_OF_MEMORY,
            Error::Busy(_) => AERO_ERROR_BUSY,
        };
        Failure::new(status, err.to_string())
    }
}

/// Name of a status as a NUL-terminated static string, e.g. `"AERO_ERROR_NULL_POINTER"`.
fn status_name(status: AeroStatus) -> &'static CStr {
    match status {
        AERO_OK => c"AERO_OK: success",
        AERO_ERROR_INVALID_ARGUMENT => c"AERO_ERROR_INVALID_ARGUMENT: invalid argument",
        AERO_ERROR_NULL_POINTER => c"AERO_ERROR_NULL_POINTER: a required pointer is NULL",
        AERO_ERROR_BUFFER_TOO_SMALL => c"AERO_ERROR_BUFFER_TOO_SMALL: output buffer too small",
        AERO_ERROR_IO => c"AERO_ERROR_IO: input/output error",
        AERO_ERROR_FORMAT => c"AERO_ERROR_FORMAT: malformed file content",
        AERO_ERROR_UNSUPPORTED => c"AERO_ERROR_UNSUPPORTED: unsupported",
        AERO_ERROR_NUMERICAL => c"AERO_ERROR_NUMERICAL: numerical error (NaN or infinity)",
        AERO_ERROR_CANCELLED => c"AERO_ERROR_CANCELLED: cancelled",
        AERO_ERROR_UNINITIALIZED => {
            c"AERO_ERROR_UNINITIALIZED: definition not from its aero_*_def_default()"
        }
        AERO_ERROR_PANIC => c"AERO_ERROR_PANIC: internal error caught at the C boundary",
        AERO_ERROR_OUT_OF_MEMORY => c"AERO_ERROR_OUT_OF_MEMORY: allocation too large",
        AERO_ERROR_BUSY => c"AERO_ERROR_BUSY: the handle is in use by another call",
        _ => c"unknown AeroStatus",
    }
}

/// A short, static, NUL-terminated description of `status`, starting with its macro name
/// (`"AERO_ERROR_NULL_POINTER: ..."`). Any value is accepted; unknown ones give
/// `"unknown AeroStatus"`. Never NULL; do not free. Thread-safe.
///
/// @param status any value returned by an aero function.
#[no_mangle]
pub extern "C" fn aero_status_string(status: AeroStatus) -> *const c_char {
    super::call_value(c"unknown AeroStatus".as_ptr(), || {
        status_name(status).as_ptr()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_status_has_its_own_name() {
        let mut seen = std::collections::HashSet::new();
        for status in AERO_OK..=AERO_ERROR_BUSY {
            // SAFETY: aero_status_string returns a static NUL-terminated string.
            let text = unsafe { CStr::from_ptr(aero_status_string(status)) };
            let text = text.to_str().unwrap();
            assert!(text.starts_with("AERO_"), "{status}: {text}");
            assert!(seen.insert(text.to_string()));
        }
        // SAFETY: as above.
        let unknown = unsafe { CStr::from_ptr(aero_status_string(9999)) };
        assert_eq!(unknown.to_str().unwrap(), "unknown AeroStatus");
    }

    #[test]
    fn errors_map_to_their_status() {
        let cases = [
            (Error::invalid("x"), AERO_ERROR_INVALID_ARGUMENT),
            (Error::Unsupported("x".into()), AERO_ERROR_UNSUPPORTED),
            (Error::Numerical("x".into()), AERO_ERROR_NUMERICAL),
            (Error::Cancelled("x".into()), AERO_ERROR_CANCELLED),
            (Error::OutOfMemory("x".into()), AERO_ERROR_OUT_OF_MEMORY),
            (Error::Busy("x".into()), AERO_ERROR_BUSY),
            (Error::io(std::path::Path::new("p"), "gone"), AERO_ERROR_IO),
            (
                Error::format(std::path::Path::new("p"), "bad"),
                AERO_ERROR_FORMAT,
            ),
        ];
        for (err, status) in cases {
            let text = err.to_string();
            let failure = Failure::from(err);
            assert_eq!(failure.status, status);
            assert_eq!(failure.message, text);
        }
    }
}
