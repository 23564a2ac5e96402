//! Progress and cancellation of a voxelisation from C: the work runs on a helper thread
//! (which hands the rays to the library's worker threads) while the calling thread asks the
//! host's callback, every [`POLL_INTERVAL`], whether to go on. The callback therefore runs
//! on the host's own thread, as the trainer's does, and a stop reaches every worker within
//! one column's rays.

use std::ffi::c_void;
use std::time::Duration;

use crate::model::mesh::VoxelizeControl;

/// Called about every 50 ms while a mesh is read and voxelised, on the thread that made the
/// call: columns cast so far, and columns of the grid (0 while the mesh is still being read
/// or its BVH built). Return non-zero to stop; the call then returns `AERO_ERROR_CANCELLED`.
pub type AeroVoxelizeProgressFn =
    Option<unsafe extern "C" fn(columns_done: u64, columns_total: u64, user: *mut c_void) -> i32>;

/// How often the host's callback is asked.
const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// Runs `work` with a control that `progress` can cancel. Without a callback the work runs
/// on the calling thread and nothing else happens.
///
/// # Safety
/// `progress`, when given, must be safe to call with `user` from the calling thread.
pub(crate) unsafe fn with_progress<R: Send>(
    progress: AeroVoxelizeProgressFn,
    user: *mut c_void,
    work: impl FnOnce(&VoxelizeControl) -> crate::Result<R> + Send,
) -> crate::Result<R> {
    let control = VoxelizeControl::new();
    let Some(callback) = progress else {
        return work(&control);
    };
    let caller = std::thread::current();
    std::thread::scope(|scope| {
        let control = &control;
        let worker = scope.spawn(move || {
            let result = work(control);
            caller.unpark();
            result
        });
        let mut asked = false;
        while !worker.is_finished() {
            std::thread::park_timeout(POLL_INTERVAL);
            if asked || worker.is_finished() {
                continue;
            }
            let (done, total) = control.progress();
            // SAFETY: the host's callback with its own pointer, on its own thread (caller).
            if unsafe { callback(done as u64, total as u64, user) } != 0 {
                control.cancel();
                asked = true;
            }
        }
        worker
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}
