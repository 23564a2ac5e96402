//! The live handles: each constructor records its handle's address and type, each
//! `aero_*_free` removes it first, and every call looks its handle up before it touches it.
//! A freed handle, a second free, a pointer of another handle type or one that never came
//! from the library is then an error (or, for a free, nothing) instead of a use after free.
//!
//! What this cannot see: a freed handle whose address the allocator has since given to a
//! new handle of the same type is that new handle.
//!
//! A call takes its hold on the handle (its in-use guard, or a model's user count) while
//! the registry is locked for reading, and a free removes the handle under the write lock
//! before it waits for the holds to end, so no call can reach a handle being freed.

use std::any::TypeId;
use std::collections::HashMap;
use std::sync::{OnceLock, RwLock, RwLockReadGuard, RwLockWriteGuard};

use super::Failure;

/// A handle type the registry knows.
pub(crate) trait LiveHandle: 'static {
    /// The C type's name, for messages ("AeroTunnel").
    const NAME: &'static str;
}

type Registry = HashMap<usize, TypeId>;

fn registry() -> &'static RwLock<Registry> {
    static LIVE: OnceLock<RwLock<Registry>> = OnceLock::new();
    LIVE.get_or_init(Default::default)
}

// Each update is one insert or remove, so a poisoned lock still holds a consistent map.
fn read() -> RwLockReadGuard<'static, Registry> {
    registry().read().unwrap_or_else(|p| p.into_inner())
}

fn write() -> RwLockWriteGuard<'static, Registry> {
    registry().write().unwrap_or_else(|p| p.into_inner())
}

/// Records a new handle (its constructor calls this once the handle is boxed).
pub(crate) fn register<H: LiveHandle>(handle: *const H) {
    write().insert(handle as usize, TypeId::of::<H>());
}

/// Forgets `handle`; `false` when it was not a live `H` (NULL, freed, foreign), and then
/// the caller must not touch it.
pub(crate) fn unregister<H: LiveHandle>(handle: *const H) -> bool {
    let mut live = write();
    let key = handle as usize;
    if live.get(&key) != Some(&TypeId::of::<H>()) {
        return false;
    }
    live.remove(&key);
    true
}

/// Runs `hold` on the live handle behind `handle` while no free can remove it, and returns
/// what it returns (a hold that makes a later free wait for it). `AERO_ERROR_NULL_POINTER`
/// for NULL, `AERO_ERROR_INVALID_ARGUMENT` when `handle` is not a live `H`; `name` is the
/// argument's name.
pub(crate) fn enter<'a, H: LiveHandle, T>(
    handle: *const H,
    name: &str,
    hold: impl FnOnce(&'a H) -> Result<T, Failure>,
) -> Result<T, Failure> {
    if handle.is_null() {
        return Err(Failure::null(name));
    }
    let live = read();
    if live.get(&(handle as usize)) != Some(&TypeId::of::<H>()) {
        return Err(Failure::invalid(format!(
            "`{name}` is not a live {} handle (freed already, or not made by this library)",
            H::NAME
        )));
    }
    // SAFETY: registered, so boxed and not yet freed: a free unregisters under the write
    // lock, which waits for this read lock, and then waits for the hold taken here.
    let result = hold(unsafe { &*handle });
    drop(live);
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::{AERO_ERROR_INVALID_ARGUMENT, AERO_ERROR_NULL_POINTER};

    struct Probe(u32);
    impl LiveHandle for Probe {
        const NAME: &'static str = "Probe";
    }
    struct Other;
    impl LiveHandle for Other {
        const NAME: &'static str = "Other";
    }

    #[test]
    fn freed_null_and_mistyped_handles_are_refused() {
        let handle = Box::into_raw(Box::new(Probe(7)));
        register(handle);
        assert_eq!(enter(handle, "p", |p| Ok(p.0)).unwrap(), 7);
        let mistyped = enter(handle.cast::<Other>(), "p", |_| Ok(())).unwrap_err();
        assert!(
            mistyped.message.contains("not a live Other"),
            "{mistyped:?}"
        );
        assert!(!unregister(handle.cast::<Other>()));
        assert!(unregister(handle));
        assert!(!unregister(handle), "a second free is recognised");
        let freed = enter(handle, "p", |_| Ok(())).unwrap_err();
        assert_eq!(freed.status, AERO_ERROR_INVALID_ARGUMENT);
        let null = enter(std::ptr::null::<Probe>(), "p", |_| Ok(())).unwrap_err();
        assert_eq!(null.status, AERO_ERROR_NULL_POINTER);
        // SAFETY: from Box::into_raw, unregistered, not used afterwards.
        drop(unsafe { Box::from_raw(handle) });
    }
}
