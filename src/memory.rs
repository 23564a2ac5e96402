//! Allocations whose size a caller controls: reserved with `try_reserve`, so an impossible
//! request becomes [`Error::OutOfMemory`] instead of aborting the host process.

use crate::{Error, Result};

/// A vector of `len` default values, or `OutOfMemory` naming `what`.
pub fn zeroed_vec<T: Clone + Default>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = with_capacity(len, what)?;
    v.resize(len, T::default());
    Ok(v)
}

/// An empty vector with room for `len` elements, or `OutOfMemory` naming `what`.
pub fn with_capacity<T>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    reserve(&mut v, len, what)?;
    Ok(v)
}

/// Makes room for `additional` more elements in `v`, or `OutOfMemory` naming `what`.
pub fn reserve<T>(v: &mut Vec<T>, additional: usize, what: &str) -> Result<()> {
    v.try_reserve(additional).map_err(|_| {
        Error::OutOfMemory(format!(
            "cannot allocate {what}: {additional} elements of {} bytes",
            std::mem::size_of::<T>()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_impossible_request_is_an_error_not_an_abort() {
        let err = zeroed_vec::<u64>(usize::MAX / 4, "test buffer").unwrap_err();
        assert!(matches!(err, Error::OutOfMemory(_)), "{err}");
        assert_eq!(zeroed_vec::<u8>(3, "small").unwrap(), vec![0, 0, 0]);
    }
}
