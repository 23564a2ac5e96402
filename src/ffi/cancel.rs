//! `aero_tunnel_cancel`: stopping a tunnel's evaluation from another thread.
//!
//! The cancel flags live in a registry keyed by handle address rather than inside the
//! handle, so a cancelling thread never touches the tunnel a running call has borrowed
//! exclusively (and a stale or foreign pointer is recognised instead of dereferenced).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use super::{call, AeroStatus, AeroTunnel, Failure};

fn registry() -> &'static Mutex<HashMap<usize, Arc<AtomicBool>>> {
    static FLAGS: OnceLock<Mutex<HashMap<usize, Arc<AtomicBool>>>> = OnceLock::new();
    FLAGS.get_or_init(Default::default)
}

fn lock() -> std::sync::MutexGuard<'static, HashMap<usize, Arc<AtomicBool>>> {
    // A panic while holding the lock cannot leave the map inconsistent (single inserts and
    // removes), so a poisoned lock is still usable.
    registry().lock().unwrap_or_else(|p| p.into_inner())
}

/// Records the cancel flag of the tunnel behind `handle` (called by `aero_tunnel_new`).
pub(crate) fn register(handle: *const AeroTunnel, flag: Arc<AtomicBool>) {
    lock().insert(handle as usize, flag);
}

/// Forgets the tunnel behind `handle` (called by `aero_tunnel_free`).
pub(crate) fn unregister(handle: *const AeroTunnel) {
    lock().remove(&(handle as usize));
}

/// Asks the tunnel's running `aero_tunnel_run` or `aero_tunnel_step` to stop; it then
/// returns `AERO_ERROR_CANCELLED` within about a thousand particle flights (free solver),
/// one time step (collisional solver) or at the end of the lattice step in progress
/// (lattice solver; its flow is kept for the next run), with the metrics and heat map reset. When no call is
/// running, the next one stops at once. Safe to call from any thread, also while another
/// thread is inside a call on the same tunnel (the only such exception).
///
/// @param t the tunnel (a live handle from `aero_tunnel_new`).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (`t` is not
///         a live tunnel handle).
#[no_mangle]
pub extern "C" fn aero_tunnel_cancel(t: *const AeroTunnel) -> AeroStatus {
    call("aero_tunnel_cancel", || {
        if t.is_null() {
            return Err(Failure::null("t"));
        }
        match lock().get(&(t as usize)) {
            Some(flag) => {
                flag.store(true, Ordering::SeqCst);
                Ok(())
            }
            None => Err(Failure::invalid("`t` is not a live AeroTunnel handle")),
        }
    })
}
