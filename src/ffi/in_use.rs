//! The in-use guard of a handle whose calls run host callbacks: a call that changes the
//! handle takes it exclusively, lends it out while the host's callback runs (so the callback
//! may read it), and every call that finds it taken returns `AERO_ERROR_BUSY` instead of
//! changing it underneath the running call. Freeing a handle in use is deferred until the
//! running call returns. [`Guarded`] puts a handle's state behind the guard for handles
//! whose calls run no callbacks (environments, policies).

use std::cell::UnsafeCell;
use std::sync::{Condvar, Mutex, MutexGuard};

use super::live::{self, LiveHandle};
use super::{Failure, AERO_ERROR_BUSY};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// No call inside.
    Idle,
    /// A changing call runs library code.
    Changing,
    /// A changing call waits for the host's callback; reads are allowed.
    InCallback,
    /// A reading call runs; afterwards the phase returns to `after`.
    Reading { after: Parked },
}

/// Where a read returns to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Parked {
    Idle,
    InCallback,
}

#[derive(Debug)]
struct State {
    phase: Phase,
    free_requested: bool,
    /// Threads waiting on `read_done`: a call wakes them only when there are any, since a
    /// wake-up is a system call (about a microsecond, next to a read of a few nanoseconds).
    waiting: u32,
}

impl State {
    /// Waits on `done` until notified, counted in `waiting`.
    fn wait<'a>(mut guard: MutexGuard<'a, State>, done: &Condvar) -> MutexGuard<'a, State> {
        guard.waiting += 1;
        let mut guard = done.wait(guard).unwrap_or_else(|p| p.into_inner());
        guard.waiting -= 1;
        guard
    }

    /// Wakes the waiting threads, if any.
    fn wake(&self, done: &Condvar) {
        if self.waiting > 0 {
            done.notify_all();
        }
    }
}

/// A handle's in-use state.
#[derive(Debug)]
pub(crate) struct InUse {
    state: Mutex<State>,
    read_done: Condvar,
}

impl Default for InUse {
    fn default() -> Self {
        InUse {
            state: Mutex::new(State {
                phase: Phase::Idle,
                free_requested: false,
                waiting: 0,
            }),
            read_done: Condvar::new(),
        }
    }
}

fn busy(what: &str) -> Failure {
    Failure::new(
        AERO_ERROR_BUSY,
        format!(
            "the {what} is in use by another call (on another thread, or from a callback of that call); nothing was changed"
        ),
    )
}

impl InUse {
    fn lock(&self) -> MutexGuard<'_, State> {
        // Every update is a single assignment, so a poisoned lock still holds a valid state.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Takes the handle for a call that changes it; `AERO_ERROR_BUSY` when any call is
    /// inside. `what` names the handle in the message.
    pub fn change(&self, what: &str) -> Result<Changing<'_>, Failure> {
        let mut state = self.lock();
        if state.phase != Phase::Idle || state.free_requested {
            return Err(busy(what));
        }
        state.phase = Phase::Changing;
        Ok(Changing {
            in_use: self,
            finished: false,
        })
    }

    /// Takes the handle for a call that only reads it: allowed when idle and from inside a
    /// changing call's callback, `AERO_ERROR_BUSY` otherwise.
    pub fn read(&self, what: &str) -> Result<Reading<'_>, Failure> {
        let mut state = self.lock();
        let after = match state.phase {
            Phase::Idle => Parked::Idle,
            Phase::InCallback => Parked::InCallback,
            _ => return Err(busy(what)),
        };
        state.phase = Phase::Reading { after };
        Ok(Reading { in_use: self })
    }

    /// Whether the handle may be freed now (`true`), or a call is inside and will free it
    /// when it returns (`false`; the request is recorded). Waits for a running read.
    pub fn request_free(&self) -> bool {
        let mut state = self.lock();
        while matches!(state.phase, Phase::Reading { .. }) {
            state = State::wait(state, &self.read_done);
        }
        if state.phase == Phase::Idle {
            return true;
        }
        state.free_requested = true;
        false
    }

    /// Waits until no call is inside (for handles whose calls always return without the
    /// freeing thread's help: no callbacks), so the handle may then be freed.
    fn wait_idle(&self) {
        let mut state = self.lock();
        while state.phase != Phase::Idle {
            state = State::wait(state, &self.read_done);
        }
    }
}

/// A changing call's hold on the handle; released on drop (also when unwinding).
pub(crate) struct Changing<'a> {
    in_use: &'a InUse,
    finished: bool,
}

impl Changing<'_> {
    /// Lends the handle to readers while the host's callback runs, then takes it back
    /// (waiting for a read in progress on another thread).
    pub fn during_callback<R>(&mut self, callback: impl FnOnce() -> R) -> R {
        self.in_use.lock().phase = Phase::InCallback;
        let result = callback();
        let mut state = self.in_use.lock();
        while matches!(state.phase, Phase::Reading { .. }) {
            state = State::wait(state, &self.in_use.read_done);
        }
        state.phase = Phase::Changing;
        result
    }

    /// Whether `aero_*_free` was called while the handle was lent out.
    pub fn free_requested(&self) -> bool {
        self.in_use.lock().free_requested
    }

    /// Releases the handle; returns whether it must now be freed (a deferred free).
    pub fn finish(mut self) -> bool {
        self.finished = true;
        let mut state = self.in_use.lock();
        state.phase = Phase::Idle;
        state.wake(&self.in_use.read_done);
        state.free_requested
    }
}

impl Drop for Changing<'_> {
    fn drop(&mut self) {
        if !self.finished {
            // Unwinding: release the handle but do not free it (the panic is reported).
            let mut state = self.in_use.lock();
            state.phase = Phase::Idle;
            state.free_requested = false;
            state.wake(&self.in_use.read_done);
        }
    }
}

/// A reading call's hold on the handle; released on drop.
pub(crate) struct Reading<'a> {
    in_use: &'a InUse,
}

impl Drop for Reading<'_> {
    fn drop(&mut self) {
        let mut state = self.in_use.lock();
        if let Phase::Reading { after } = state.phase {
            state.phase = match after {
                Parked::Idle => Phase::Idle,
                Parked::InCallback => Phase::InCallback,
            };
        }
        state.wake(&self.in_use.read_done);
    }
}

/// The handle a changing call gets from C (declared `T *`, not `const`), or
/// `AERO_ERROR_NULL_POINTER` naming it. It is reached shared: its guard serialises access.
///
/// # Safety
/// `handle` must be NULL or a live handle from this library.
pub(crate) unsafe fn handle_ref<'a, H>(handle: *mut H, name: &str) -> Result<&'a H, Failure> {
    // SAFETY: forwarded contract.
    unsafe { handle.as_ref() }.ok_or_else(|| Failure::null(name))
}

/// A handle's state behind its in-use guard, for handles whose calls run no host callbacks:
/// one call at a time, and a call that finds another inside returns `AERO_ERROR_BUSY`
/// naming the handle (the boundary prefixes the function's name).
pub(crate) struct Guarded<T> {
    what: &'static str,
    in_use: InUse,
    /// Reached only through `in_use`: exclusively while changing, shared while reading.
    state: UnsafeCell<T>,
}

// SAFETY: every access to `state` holds `in_use`, which admits one call at a time, so the
// state moves between threads but is never touched by two at once.
unsafe impl<T: Send> Sync for Guarded<T> {}

impl<T> Guarded<T> {
    /// `state` guarded; `what` names the handle in busy messages ("policy").
    pub fn new(what: &'static str, state: T) -> Self {
        Guarded {
            what,
            in_use: InUse::default(),
            state: UnsafeCell::new(state),
        }
    }

    /// Runs `body` with the state for reading (`AERO_ERROR_BUSY` while another call runs).
    pub fn read<R>(&self, body: impl FnOnce(&T) -> R) -> Result<R, Failure> {
        Ok(self.hold_read()?.run(body))
    }

    /// Runs `body` with the state for changing (`AERO_ERROR_BUSY` while another call runs).
    pub fn change<R>(&self, body: impl FnOnce(&mut T) -> R) -> Result<R, Failure> {
        Ok(self.hold_change()?.run(body))
    }

    /// Takes the state for one reading call, run later with [`ReadHold::run`].
    pub fn hold_read(&self) -> Result<ReadHold<'_, T>, Failure> {
        Ok(ReadHold {
            _reading: self.in_use.read(self.what)?,
            state: &self.state,
        })
    }

    /// Takes the state for one changing call, run later with [`ChangeHold::run`].
    pub fn hold_change(&self) -> Result<ChangeHold<'_, T>, Failure> {
        Ok(ChangeHold {
            changing: self.in_use.change(self.what)?,
            state: &self.state,
        })
    }

    /// Frees the boxed handle `handle` (NULL: nothing) whose guarded state `guard` returns,
    /// after waiting for a call running on another thread to return.
    ///
    /// # Safety
    /// `handle` must be NULL or come from `Box::into_raw`, be out of the live registry (so no
    /// new call can reach it), and not be used after this call.
    pub unsafe fn free<H>(handle: *mut H, guard: fn(&H) -> &Self) {
        // SAFETY: NULL or live (caller).
        let Some(live) = (unsafe { handle.as_ref() }) else {
            return;
        };
        guard(live).in_use.wait_idle();
        // SAFETY: no call is inside and the caller gives up the pointer.
        drop(unsafe { Box::from_raw(handle) });
    }
}

/// A reading call's hold on a [`Guarded`] state.
pub(crate) struct ReadHold<'a, T> {
    _reading: Reading<'a>,
    state: &'a UnsafeCell<T>,
}

impl<T> ReadHold<'_, T> {
    /// Runs `body` with the state, then releases it.
    pub fn run<R>(self, body: impl FnOnce(&T) -> R) -> R {
        // SAFETY: the read hold excludes every change until it is dropped.
        body(unsafe { &*self.state.get() })
    }
}

/// A changing call's hold on a [`Guarded`] state.
pub(crate) struct ChangeHold<'a, T> {
    changing: Changing<'a>,
    state: &'a UnsafeCell<T>,
}

impl<T> ChangeHold<'_, T> {
    /// Runs `body` with the state, then releases it.
    pub fn run<R>(self, body: impl FnOnce(&mut T) -> R) -> R {
        // SAFETY: the change hold excludes every other access until it is released.
        let result = body(unsafe { &mut *self.state.get() });
        // No callback runs inside, so no free can have been deferred to this call.
        self.changing.finish();
        result
    }
}

/// Runs `body` changing the guarded state `guard` of the live handle `handle` (named `name`):
/// `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` for a handle that is not live,
/// `AERO_ERROR_BUSY` while another call runs on it.
pub(crate) fn change_live<H: LiveHandle, T: 'static, R>(
    handle: *const H,
    name: &str,
    guard: fn(&H) -> &Guarded<T>,
    body: impl FnOnce(&mut T) -> R,
) -> Result<R, Failure> {
    Ok(live::enter(handle, name, |h| guard(h).hold_change())?.run(body))
}

/// [`change_live`] for a reading call.
pub(crate) fn read_live<H: LiveHandle, T: 'static, R>(
    handle: *const H,
    name: &str,
    guard: fn(&H) -> &Guarded<T>,
    body: impl FnOnce(&T) -> R,
) -> Result<R, Failure> {
    Ok(live::enter(handle, name, |h| guard(h).hold_read())?.run(body))
}

/// The users of a handle that any number of calls may read at once (a model): a free waits
/// until the calls inside have returned.
#[derive(Debug, Default)]
pub(crate) struct Users {
    count: Mutex<usize>,
    left: Condvar,
}

impl Users {
    fn lock(&self) -> MutexGuard<'_, usize> {
        // Every update is a single assignment, so a poisoned lock still holds a valid count.
        self.count.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Counts one more call inside until the hold is dropped.
    pub fn hold(&self) -> UserHold<'_> {
        *self.lock() += 1;
        UserHold { users: self }
    }

    /// Waits until no call is inside.
    pub fn wait_idle(&self) {
        let mut count = self.lock();
        while *count > 0 {
            count = self.left.wait(count).unwrap_or_else(|p| p.into_inner());
        }
    }
}

/// One call's hold on a shared handle; released on drop (also when unwinding).
pub(crate) struct UserHold<'a> {
    users: &'a Users,
}

impl Drop for UserHold<'_> {
    fn drop(&mut self) {
        let mut count = self.users.lock();
        *count -= 1;
        if *count == 0 {
            self.users.left.notify_all();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_changes_are_busy_and_reads_are_lent_during_callbacks() {
        let in_use = InUse::default();
        let mut outer = in_use.change("trainer").unwrap();
        assert_eq!(
            in_use.change("trainer").err().unwrap().status,
            AERO_ERROR_BUSY
        );
        assert!(in_use.read("trainer").is_err());
        outer.during_callback(|| {
            assert!(in_use.change("trainer").is_err());
            let read = in_use.read("trainer").unwrap();
            assert!(in_use.read("trainer").is_err());
            drop(read);
            assert!(!in_use.request_free());
        });
        assert!(outer.free_requested());
        assert!(outer.finish());
    }

    #[test]
    fn idle_handles_are_free_to_use_and_to_free() {
        let in_use = InUse::default();
        drop(in_use.read("policy").unwrap());
        let change = in_use.change("policy").unwrap();
        assert!(!change.finish());
        assert!(in_use.request_free());
    }

    #[test]
    fn guarded_state_is_one_call_at_a_time() {
        let guarded = Guarded::new("policy", 1);
        let nested = guarded.change(|v| {
            *v += 1;
            guarded.read(|v| *v).unwrap_err().status
        });
        assert_eq!(nested.unwrap(), AERO_ERROR_BUSY);
        let message = guarded
            .change(|_| guarded.change(|_| ()).unwrap_err().message)
            .unwrap();
        assert!(message.contains("the policy is in use"), "{message}");
        assert_eq!(guarded.read(|v| *v).unwrap(), 2);
        // SAFETY: from Box::into_raw, not used afterwards.
        unsafe { Guarded::free(Box::into_raw(Box::new(guarded)), |g| g) };
    }
}
