//! The in-use guard of a handle whose calls run host callbacks: a call that changes the
//! handle takes it exclusively, lends it out while the host's callback runs (so the callback
//! may read it), and every call that finds it taken returns `AERO_ERROR_BUSY` instead of
//! changing it underneath the running call. Freeing a handle in use is deferred until the
//! running call returns.

use std::sync::{Condvar, Mutex, MutexGuard};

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
            }),
            read_done: Condvar::new(),
        }
    }
}

fn busy(what: &str) -> Failure {
    Failure::new(
        AERO_ERROR_BUSY,
        format!(
            "the {what} is in use by another call (from its own progress callback, or on another thread); nothing was changed"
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
            state = self
                .read_done
                .wait(state)
                .unwrap_or_else(|p| p.into_inner());
        }
        if state.phase == Phase::Idle {
            return true;
        }
        state.free_requested = true;
        false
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
            state = self
                .in_use
                .read_done
                .wait(state)
                .unwrap_or_else(|p| p.into_inner());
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
        self.in_use.read_done.notify_all();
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
}
