//! The panic boundary every export runs behind, and the per-thread last-error message.

use std::cell::{Cell, RefCell};
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::status::{AeroStatus, Failure, AERO_ERROR_PANIC, AERO_OK};

thread_local! {
    /// Detail of the last failed status-returning call on this thread.
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
    /// Whether `LAST_ERROR` is current, i.e. the last status-returning call failed. A plain
    /// flag, so the success path costs one thread-local load and no allocation.
    static HAS_ERROR: Cell<bool> = const { Cell::new(false) };
    /// Depth of exports running on this thread; a panic inside one is reported through
    /// `aero_last_error`, so the panic hook stays quiet.
    static IN_EXPORT: Cell<u32> = const { Cell::new(0) };
}

/// Installs (once) a panic hook that keeps panics caught at the boundary off the host's
/// stderr: those inside an export on the calling thread and those on the library's worker
/// threads (rayon hands them to the export's thread). Other panics reach the previous hook.
fn install_quiet_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let caught = IN_EXPORT.get() > 0 || rayon::current_thread_index().is_some();
            if !caught {
                previous(info);
            }
        }));
    });
}

/// `catch_unwind` with the quiet hook and this thread marked as inside an export.
fn catch<T>(body: impl FnOnce() -> T) -> std::thread::Result<T> {
    install_quiet_panic_hook();
    IN_EXPORT.set(IN_EXPORT.get() + 1);
    let result = catch_unwind(AssertUnwindSafe(body));
    IN_EXPORT.set(IN_EXPORT.get() - 1);
    result
}

/// Runs the body of a status-returning export: clears this thread's last error, maps
/// `Err(failure)` to its status and keeps `"function: message"` for `aero_last_error()`, and
/// turns a panic into `AERO_ERROR_PANIC`. `function` is the C name of the export.
pub(crate) fn call(function: &str, body: impl FnOnce() -> Result<(), Failure>) -> AeroStatus {
    clear_last_error();
    match catch(body) {
        Ok(Ok(())) => AERO_OK,
        Ok(Err(failure)) => {
            set_last_error(function, &failure.message);
            failure.status
        }
        Err(payload) => {
            set_last_error(function, &panic_message(payload.as_ref()));
            AERO_ERROR_PANIC
        }
    }
}

/// Runs the body of an export that returns a value rather than a status (constructors of
/// defaults, `*_free`, version queries): a panic yields `fallback` and leaves its message in
/// `aero_last_error()`; otherwise the last error is not touched.
pub(crate) fn call_value<T>(fallback: T, body: impl FnOnce() -> T) -> T {
    catch(body).unwrap_or_else(|payload| {
        set_last_error("aero", &panic_message(payload.as_ref()));
        fallback
    })
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let detail = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown cause".to_string());
    format!("internal error (panic): {detail}")
}

fn clear_last_error() {
    HAS_ERROR.set(false);
}

/// Stores `"function: message"` as this thread's last error (NUL bytes become spaces).
fn set_last_error(function: &str, message: &str) {
    let text = format!("{function}: {message}").replace('\0', " ");
    let text = CString::new(text).unwrap_or_default();
    LAST_ERROR.with(|last| *last.borrow_mut() = text);
    HAS_ERROR.set(true);
}

/// Detail of the last failure on the calling thread, for example
/// `"aero_tunnel_new: air_speed_mph must be within 10..120 mph, got 500"`, or `""` when
/// the last status-returning call on this thread succeeded (or none was made).
///
/// Every call that returns an `AeroStatus` first clears the message, so it always belongs to
/// the most recent such call. Never NULL. The string is owned by the library and stays valid
/// until the next status-returning `aero_*` call on the same thread; copy it to keep it.
/// Thread-safe: each thread has its own message.
#[no_mangle]
pub extern "C" fn aero_last_error() -> *const c_char {
    call_value(c"".as_ptr(), || {
        if HAS_ERROR.get() {
            LAST_ERROR.with(|last| last.borrow().as_ptr())
        } else {
            c"".as_ptr()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::status::AERO_ERROR_INVALID_ARGUMENT;
    use std::ffi::CStr;

    fn last_error() -> String {
        // SAFETY: aero_last_error never returns NULL and the string lives until the next call.
        unsafe { CStr::from_ptr(aero_last_error()) }
            .to_str()
            .unwrap()
            .to_string()
    }

    #[test]
    fn failure_sets_status_and_message_and_success_clears_it() {
        let status = call("aero_test", || Err(Failure::invalid("bad value")));
        assert_eq!(status, AERO_ERROR_INVALID_ARGUMENT);
        assert_eq!(last_error(), "aero_test: bad value");
        assert_eq!(call("aero_test", || Ok(())), AERO_OK);
        assert_eq!(last_error(), "");
    }

    #[test]
    fn panic_becomes_a_status() {
        let status = call("aero_test", || panic!("boom {}", 7));
        assert_eq!(status, AERO_ERROR_PANIC);
        assert_eq!(last_error(), "aero_test: internal error (panic): boom 7");
        let value = call_value(5u32, || panic!("static text"));
        assert_eq!(value, 5);
        assert!(last_error().contains("static text"));
    }

    #[test]
    fn caught_panics_stay_off_stderr_and_others_do_not() {
        use std::sync::atomic::{AtomicU32, Ordering};
        static REPORTED: AtomicU32 = AtomicU32::new(0);
        // Stands for the default hook (which prints to stderr).
        std::panic::set_hook(Box::new(|_| {
            REPORTED.fetch_add(1, Ordering::SeqCst);
        }));
        assert_eq!(call("aero_test", || panic!("inside")), AERO_ERROR_PANIC);
        let from_worker = call("aero_test", || {
            rayon::scope(|s| s.spawn(|_| panic!("on a worker thread")));
            Ok(())
        });
        assert_eq!(from_worker, AERO_ERROR_PANIC);
        assert!(
            last_error().contains("on a worker thread"),
            "{}",
            last_error()
        );
        assert_eq!(REPORTED.load(Ordering::SeqCst), 0);
        let outside = std::panic::catch_unwind(|| panic!("outside"));
        assert!(outside.is_err());
        assert_eq!(REPORTED.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn messages_are_per_thread() {
        call("aero_test", || Err(Failure::invalid("main thread")));
        let other = std::thread::spawn(last_error).join().unwrap();
        assert_eq!(other, "");
        assert!(last_error().contains("main thread"));
    }
}
