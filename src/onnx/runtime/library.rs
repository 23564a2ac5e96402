//! Loading the ONNX Runtime shared library at run time.
//!
//! The path comes from an explicit argument ([`init`]) or else the environment variable
//! `ORT_DYLIB_PATH`. Before handing the path to `ort` (which panics on a bad library), the
//! file is opened here and checked for the ONNX Runtime entry point and a compatible API
//! version, so a missing or wrong library is an [`Error::Unsupported`] naming the path.
//! One process loads one ONNX Runtime: the first successful [`init`] fixes the path.

use std::ffi::CStr;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::Error;

/// Environment variable read when no explicit library path is given.
pub const ORT_DYLIB_PATH: &str = "ORT_DYLIB_PATH";

static LOADED: Mutex<Option<PathBuf>> = Mutex::new(None);

/// Load ONNX Runtime from `library` (or, when `None`, from `$ORT_DYLIB_PATH`) and return
/// the canonical path in use. Calling again with the same library, or with `None` once a
/// library is loaded, is a cheap no-op; asking for a different library afterwards is an
/// error (a process holds one ONNX Runtime).
pub fn init(library: Option<&Path>) -> crate::Result<PathBuf> {
    let mut loaded = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    let requested = match library {
        Some(path) => path.to_path_buf(),
        None => {
            if let Some(path) = loaded.as_ref() {
                return Ok(path.clone());
            }
            match std::env::var_os(ORT_DYLIB_PATH) {
                Some(p) if !p.is_empty() => PathBuf::from(p),
                _ => {
                    return Err(Error::Unsupported(format!(
                    "ONNX Runtime library not found: no path given and {ORT_DYLIB_PATH} is not set"
                )))
                }
            }
        }
    };
    let absolute = std::fs::canonicalize(&requested).map_err(|e| {
        Error::Unsupported(format!("ONNX Runtime library {}: {e}", requested.display()))
    })?;
    if let Some(path) = loaded.as_ref() {
        if *path == absolute {
            return Ok(absolute);
        }
        return Err(Error::Unsupported(format!(
            "ONNX Runtime is already loaded from {}; cannot switch to {}",
            path.display(),
            absolute.display()
        )));
    }
    let version = probe(&absolute)?;
    let text = absolute.to_str().ok_or_else(|| {
        Error::Unsupported(format!(
            "ONNX Runtime library path {} is not UTF-8",
            absolute.display()
        ))
    })?;
    ort::init_from(text)
        .with_name("aero")
        .with_telemetry(false)
        .commit()
        .map_err(|e| {
            Error::Unsupported(format!(
                "ONNX Runtime {version} at {}: environment creation failed: {e}",
                absolute.display()
            ))
        })?;
    *loaded = Some(absolute.clone());
    Ok(absolute)
}

/// The library loaded by [`init`], if any.
pub fn loaded_library() -> Option<PathBuf> {
    LOADED.lock().unwrap_or_else(|p| p.into_inner()).clone()
}

/// Open `path` and check that it is an ONNX Runtime new enough for `ort`; returns its
/// version string.
fn probe(path: &Path) -> crate::Result<String> {
    let fail = |what: String| {
        Error::Unsupported(format!("ONNX Runtime library {}: {what}", path.display()))
    };
    // SAFETY: opening a shared library runs its initialisers; the file is the one the user
    // named as ONNX Runtime, which is what loading it means.
    let library = unsafe { libloading::Library::new(path) }.map_err(|e| fail(e.to_string()))?;
    type GetApiBase = unsafe extern "C" fn() -> *const ort_sys::OrtApiBase;
    // SAFETY: `OrtGetApiBase` has this signature in every ONNX Runtime release.
    let get_base: libloading::Symbol<GetApiBase> = unsafe { library.get(b"OrtGetApiBase\0") }
        .map_err(|_| fail("not an ONNX Runtime library (no OrtGetApiBase symbol)".into()))?;
    // SAFETY: the entry point takes no arguments and returns a static table or null.
    let base = unsafe { get_base() };
    if base.is_null() {
        return Err(fail("OrtGetApiBase returned null".into()));
    }
    // SAFETY: `base` is non-null and points at ONNX Runtime's static `OrtApiBase`.
    let base = unsafe { &*base };
    let (Some(get_version), Some(get_api)) = (base.GetVersionString, base.GetApi) else {
        return Err(fail("incomplete OrtApiBase".into()));
    };
    // SAFETY: returns a static NUL-terminated string.
    let version = unsafe { CStr::from_ptr(get_version()) }
        .to_string_lossy()
        .into_owned();
    let minor: u32 = version
        .split('.')
        .nth(1)
        .and_then(|m| m.parse().ok())
        .unwrap_or(0);
    if minor < ort::MINOR_VERSION {
        return Err(fail(format!(
            "version {version} is too old; 1.{} or newer is needed",
            ort::MINOR_VERSION
        )));
    }
    // SAFETY: asks for the API table of the version `ort` was built for; null if unsupported.
    if unsafe { get_api(ort_sys::ORT_API_VERSION) }.is_null() {
        return Err(fail(format!(
            "version {version} does not offer API {}",
            ort_sys::ORT_API_VERSION
        )));
    }
    // The library stays loaded for the life of the process (`ort` opens it again and keeps
    // it); unloading ONNX Runtime while its threads may exist is not safe.
    std::mem::forget(library);
    Ok(version)
}
