//! Every file aero reads whole (configurations, policies, ONNX models, checkpoints, search
//! states): only a regular file is read (a symbolic link is followed to one), and no more
//! than the reader's documented limit, checked on the file's size before anything is
//! allocated. A device such as `/dev/zero` or a FIFO would otherwise be read until memory
//! runs out.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::{memory, Error, Result};

/// Largest TOML configuration read, bytes (1 MiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Largest policy (safetensors), ONNX model, checkpoint part or search state read, bytes
/// (1 GiB).
pub const MAX_STATE_BYTES: u64 = 1 << 30;

/// The bytes of the regular file `path`, at most `limit` of them; `what` names the file
/// in errors ("policy file"). Not a regular file (a device, FIFO, directory) is
/// [`Error::Io`], one over `limit` bytes [`Error::Format`].
pub fn read(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>> {
    // stat before open: opening a FIFO for reading would wait for a writer.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    check(path, &meta, limit, what)?;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    // Again on what was opened: the path may have been replaced in between.
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    check(path, &meta, limit, what)?;
    let mut bytes = memory::with_capacity(meta.len() as usize, what)?;
    // One byte past the limit tells a file that grew while being read.
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(path, limit, what));
    }
    Ok(bytes)
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    String::from_utf8(read(path, limit, what)?).map_err(|e| {
        Error::format(
            path,
            format!(
                "{what} is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

fn check(path: &Path, meta: &std::fs::Metadata, limit: u64, what: &str) -> Result<()> {
    if !meta.is_file() {
        return Err(Error::io(
            path,
            format!("the {what} is not a regular file (a device, FIFO or directory)"),
        ));
    }
    if meta.len() > limit {
        return Err(too_large(path, limit, what));
    }
    Ok(())
}

fn too_large(path: &Path, limit: u64, what: &str) -> Error {
    Error::format(
        path,
        format!("the {what} is larger than its limit of {limit} bytes"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_oversized_files_are_refused() {
        let dir = std::env::temp_dir().join(format!("aero-read-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("config.toml");
        std::fs::write(&file, "a = 1\n").unwrap();
        assert_eq!(read_text(&file, 6, "config").unwrap(), "a = 1\n");
        let big = read(&file, 5, "config").unwrap_err();
        assert!(matches!(big, Error::Format { .. }), "{big}");
        assert!(big.to_string().contains("limit of 5 bytes"), "{big}");
        let folder = read(&dir, 100, "config").unwrap_err();
        assert!(
            folder.to_string().contains("not a regular file"),
            "{folder}"
        );
        #[cfg(unix)]
        {
            let link = dir.join("zero.toml");
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
            let zero = read(&link, MAX_CONFIG_BYTES, "config").unwrap_err();
            assert!(matches!(zero, Error::Io { .. }), "{zero}");
        }
        std::fs::write(&file, [0xff, b'a']).unwrap();
        let binary = read_text(&file, 100, "config").unwrap_err();
        assert!(binary.to_string().contains("offset 0"), "{binary}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
