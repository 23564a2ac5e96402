//! `aero_tunnel_cancel`: stopping a tunnel's evaluation from another thread.
//!
//! The cancel flag sits beside the tunnel's guarded state, so a cancelling thread never
//! touches the state a running call has borrowed exclusively, and the handle is looked up
//! among the live ones first (a stale or foreign pointer is recognised, not dereferenced).

use super::{call, AeroStatus, AeroTunnel};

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
    call("aero_tunnel_cancel", || AeroTunnel::cancel(t))
}
