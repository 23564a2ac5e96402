//! `AeroTunnel`: the per-simulation state around one car.

// The safety contract of each unsafe export is its `@pre` paragraph (cbindgen copies it
// into aero.h), not a rustdoc `# Safety` heading, which would reach C readers as stray
// Markdown.
#![allow(clippy::missing_safety_doc)]

use crate::tunnel::Tunnel;

use super::{
    call, call_value, input_slice, into_handle, required, write_buffer, AeroMetrics, AeroModel,
    AeroStatus, AeroTunnelDef,
};

/// A wind tunnel around one car: its own copy of the heights, the last metrics, the heat
/// map and the live particles of the stepped simulation. Use one tunnel from one thread at
/// a time (different tunnels may run on different threads at once). Release it with
/// `aero_tunnel_free`.
pub struct AeroTunnel {
    pub(crate) tunnel: Tunnel,
}

impl AeroTunnel {
    /// The library's tunnel behind this handle.
    pub fn tunnel(&self) -> &Tunnel {
        &self.tunnel
    }
}

/// Creates a tunnel around a model.
///
/// @param m   the car; only read, and not needed after this call (the tunnel copies the
///            heights). May be shared with other threads creating tunnels at the same time.
/// @param def configuration from `aero_tunnel_def_default()`; copied, not kept.
/// @param out receives the new tunnel on success (untouched on failure); free it with
///            `aero_tunnel_free`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_UNINITIALIZED` (def not from
///         `aero_tunnel_def_default()`), `AERO_ERROR_INVALID_ARGUMENT` (a value out of range
///         or NaN; the message names the field and its range). Thread-safe.
#[no_mangle]
pub extern "C" fn aero_tunnel_new(
    m: Option<&AeroModel>,
    def: Option<&AeroTunnelDef>,
    out: Option<&mut *mut AeroTunnel>,
) -> AeroStatus {
    call("aero_tunnel_new", || {
        let model = &required(m, "m")?.model;
        let def = required(def, "def")?.to_tunnel_def()?;
        let out = required(out, "out")?;
        let tunnel = Tunnel::new(model, &def)?;
        let flag = tunnel.cancel_flag();
        into_handle(out, AeroTunnel { tunnel });
        super::cancel::register(*out, flag);
        Ok(())
    })
}

/// Replaces the tunnel's column heights (a design edit) and resets the stepped simulation.
/// The domain (inlet, parcel mass) keeps its size while the car fits under it, so successive
/// designs compare at the same inlet; a taller car enlarges it (see
/// `aero_tunnel_reserve_height`).
///
/// @param t       the tunnel.
/// @param heights `len` floats, m, row-major `[ny][nx]`, finite and >= 0; copied.
/// @param len     must equal `nx * ny` of the model the tunnel was made from.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (length
///         mismatch, bad height; the tunnel is unchanged). One thread at a time per tunnel.
///
/// @pre `heights` must be NULL or point to `len` readable floats.
#[no_mangle]
pub unsafe extern "C" fn aero_tunnel_set_heights(
    t: Option<&mut AeroTunnel>,
    heights: *const f32,
    len: usize,
) -> AeroStatus {
    call("aero_tunnel_set_heights", || {
        let tunnel = &mut required(t, "t")?.tunnel;
        // SAFETY: the caller passes `len` readable floats (header contract).
        let heights = unsafe { input_slice(heights, len, "heights") }?;
        Ok(tunnel.set_heights(heights)?)
    })
}

/// Sizes the tunnel's domain for cars up to `height` m tall (it never shrinks) and resets the
/// stepped simulation. Call it once with the tallest design a loop can make: kinetic energy
/// and collision count depend on the inlet size, so designs are comparable only when measured
/// with the same inlet.
///
/// @param t      the tunnel.
/// @param height tallest car height the domain must hold, m, finite and >= 0.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (`height` not
///         finite or negative; the tunnel is unchanged).
#[no_mangle]
pub extern "C" fn aero_tunnel_reserve_height(
    t: Option<&mut AeroTunnel>,
    height: f64,
) -> AeroStatus {
    call("aero_tunnel_reserve_height", || {
        let tunnel = &mut required(t, "t")?.tunnel;
        Ok(tunnel.reserve_height(height)?)
    })
}

/// Runs one full evaluation (`bursts` bursts of `particles` particles) by the fastest path;
/// read the result with `aero_metrics` and `aero_tunnel_heatmap`. Uses `threads` worker
/// threads; the result does not depend on their number.
///
/// @param t the tunnel.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_NUMERICAL` (a metric came out
///         NaN or infinite), `AERO_ERROR_CANCELLED` (`aero_tunnel_cancel`),
///         `AERO_ERROR_UNSUPPORTED` (a solver not available in this build). One thread at a
///         time per tunnel; the worker threads are the library's own.
#[no_mangle]
pub extern "C" fn aero_tunnel_run(t: Option<&mut AeroTunnel>) -> AeroStatus {
    call("aero_tunnel_run", || {
        required(t, "t")?.tunnel.run()?;
        Ok(())
    })
}

/// Advances the time-stepped simulation by `steps` time steps, for hosts that draw the
/// particles every frame (`aero_tunnel_particles`). Metrics and heat map accumulate.
///
/// @param t     the tunnel.
/// @param steps number of time steps (0 does nothing).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_NUMERICAL`,
///         `AERO_ERROR_UNSUPPORTED`. One thread at a time per tunnel.
#[no_mangle]
pub extern "C" fn aero_tunnel_step(t: Option<&mut AeroTunnel>, steps: u32) -> AeroStatus {
    call("aero_tunnel_step", || {
        Ok(required(t, "t")?.tunnel.step(steps)?)
    })
}

/// Clears the stepped simulation, the metrics and the heat map (heights are kept).
///
/// @param t the tunnel.
/// @return `AERO_OK` or `AERO_ERROR_NULL_POINTER`. One thread at a time per tunnel.
#[no_mangle]
pub extern "C" fn aero_tunnel_reset(t: Option<&mut AeroTunnel>) -> AeroStatus {
    call("aero_tunnel_reset", || {
        required(t, "t")?.tunnel.reset();
        Ok(())
    })
}

/// Metrics of the last `aero_tunnel_run`, or of the stepped simulation so far (all zero
/// before either).
///
/// @param t   the tunnel.
/// @param out receives the metrics.
/// @return `AERO_OK` or `AERO_ERROR_NULL_POINTER` (nothing written). May run on several
///         threads at once, but not alongside a call that changes the same tunnel.
#[no_mangle]
pub extern "C" fn aero_metrics(
    t: Option<&AeroTunnel>,
    out: Option<&mut AeroMetrics>,
) -> AeroStatus {
    call("aero_metrics", || {
        let metrics = required(t, "t")?.tunnel.metrics();
        *required(out, "out")? = AeroMetrics::from(metrics);
        Ok(())
    })
}

/// Positions of the live particles of the stepped simulation, m, as x, y, z triples.
/// Two-call pattern: with `xyz` NULL only `*count` is set; then pass a buffer of at least
/// `3 * count` floats.
///
/// @param t        the tunnel.
/// @param xyz      buffer of `capacity` floats, or NULL to query the count.
/// @param capacity length of `xyz` in floats (3 per particle).
/// @param count    receives the number of particles (not floats).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` (t or count NULL),
///         `AERO_ERROR_BUFFER_TOO_SMALL` (nothing written, `*count` untouched). Not alongside
///         a call that changes the same tunnel.
///
/// @pre `xyz` must be NULL or point to `capacity` writable floats.
#[no_mangle]
pub unsafe extern "C" fn aero_tunnel_particles(
    t: Option<&AeroTunnel>,
    xyz: *mut f32,
    capacity: usize,
    count: Option<&mut usize>,
) -> AeroStatus {
    call("aero_tunnel_particles", || {
        let particles = required(t, "t")?.tunnel.particles();
        let count = required(count, "count")?;
        if !xyz.is_null() {
            let flat = particles.as_flattened();
            // SAFETY: the caller passes `capacity` writable floats (header contract).
            unsafe { write_buffer(xyz, capacity, "xyz", flat) }?;
        }
        *count = particles.len();
        Ok(())
    })
}

/// Collisions per column of the last run or the stepped simulation so far, row-major
/// `[ny][nx]`.
///
/// @param t   the tunnel.
/// @param out buffer of `len` floats.
/// @param len its length, at least `nx * ny` (extra elements are left as they are).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_BUFFER_TOO_SMALL` (nothing
///         written). Not alongside a call that changes the same tunnel.
///
/// @pre `out` must be NULL or point to `len` writable floats.
#[no_mangle]
pub unsafe extern "C" fn aero_tunnel_heatmap(
    t: Option<&AeroTunnel>,
    out: *mut f32,
    len: usize,
) -> AeroStatus {
    call("aero_tunnel_heatmap", || {
        let tunnel = &required(t, "t")?.tunnel;
        // SAFETY: the caller passes `len` writable floats (header contract).
        unsafe { write_buffer(out, len, "out", tunnel.heatmap()) }
    })
}

/// Releases a tunnel and everything it holds. NULL is a no-op. Must not race with other
/// calls on the same tunnel.
///
/// @param t the tunnel (NULL or from `aero_tunnel_new`); invalid afterwards.
#[no_mangle]
pub extern "C" fn aero_tunnel_free(t: Option<Box<AeroTunnel>>) {
    call_value((), || {
        if let Some(t) = &t {
            super::cancel::unregister(&**t);
        }
        drop(t)
    })
}
