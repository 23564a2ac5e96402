//! Version of the C API, checked at compile time (header macros) and at run time.

use std::ffi::c_char;

/// Major version of the library and header.
pub const AERO_VERSION_MAJOR: u32 = 0;
/// Minor version of the library and header.
pub const AERO_VERSION_MINOR: u32 = 1;
/// Patch version of the library and header.
pub const AERO_VERSION_PATCH: u32 = 0;
/// `MAJOR * 1000000 + MINOR * 1000 + PATCH`; compare with `aero_version()` at run time.
pub const AERO_VERSION_NUMBER: u32 =
    AERO_VERSION_MAJOR * 1000000 + AERO_VERSION_MINOR * 1000 + AERO_VERSION_PATCH;

/// Parses a decimal `u32` at compile time.
const fn parse_u32(text: &str) -> u32 {
    let bytes = text.as_bytes();
    let mut value = 0u32;
    let mut k = 0;
    while k < bytes.len() {
        assert!(bytes[k].is_ascii_digit());
        value = value * 10 + (bytes[k] - b'0') as u32;
        k += 1;
    }
    value
}

// The header's macros are plain literals (cbindgen cannot read Cargo.toml); these keep them
// equal to the package version, so bumping one without the other does not compile.
const _: () = assert!(AERO_VERSION_MAJOR == parse_u32(env!("CARGO_PKG_VERSION_MAJOR")));
const _: () = assert!(AERO_VERSION_MINOR == parse_u32(env!("CARGO_PKG_VERSION_MINOR")));
const _: () = assert!(AERO_VERSION_PATCH == parse_u32(env!("CARGO_PKG_VERSION_PATCH")));
const _: () = assert!(AERO_VERSION_MINOR < 1000 && AERO_VERSION_PATCH < 1000);

/// The version the library was built as, `AERO_VERSION_NUMBER` of its header. A program
/// can check `aero_version() == AERO_VERSION_NUMBER` to detect a header/library mismatch.
/// Thread-safe.
#[no_mangle]
pub extern "C" fn aero_version() -> u32 {
    super::call_value(AERO_VERSION_NUMBER, || AERO_VERSION_NUMBER)
}

/// The library version as `"MAJOR.MINOR.PATCH"`. Static, never NULL; do not free.
/// Thread-safe.
#[no_mangle]
pub extern "C" fn aero_version_string() -> *const c_char {
    const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");
    super::call_value(VERSION.as_ptr().cast(), || VERSION.as_ptr().cast())
}
