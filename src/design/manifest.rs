//! A checkpoint folder as one consistent unit: each part is written under a name carrying
//! the update counter, then `manifest.json` (the counter, and the size and CRC-32 of every
//! part) is renamed into place last. A crash at any point leaves the previous manifest and the
//! parts it names intact; loading checks every part against the manifest, so files from
//! different updates can never be combined.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{read_file, Error, Result};

const MANIFEST: &str = "manifest.json";
const FORMAT: &str = "aero.checkpoint-manifest";
const VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
struct Manifest {
    format: String,
    version: u32,
    /// Update counter of the run when the parts were written.
    update: u64,
    parts: Vec<Part>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Part {
    role: String,
    file: String,
    bytes: u64,
    crc32: String,
}

fn crc32(bytes: &[u8]) -> String {
    format!("{:08x}", crc32fast::hash(bytes))
}

fn part_file(role: &str, update: u64, extension: &str) -> String {
    format!("{role}-{update:010}.{extension}")
}

/// Whether `dir` holds a checkpoint (a manifest).
pub fn exists(dir: &Path) -> bool {
    dir.join(MANIFEST).exists()
}

/// Writes `parts` (`(role, extension, bytes)`) of update `update` into `dir`, then the
/// manifest, then removes the parts of earlier updates.
pub fn save(dir: &Path, update: u64, parts: &[(&str, &str, &[u8])]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut manifest = Manifest {
        format: FORMAT.to_string(),
        version: VERSION,
        update,
        parts: Vec::with_capacity(parts.len()),
    };
    for (role, extension, bytes) in parts {
        let file = part_file(role, update, extension);
        crate::safe_file::write(&dir.join(&file), bytes)?;
        manifest.parts.push(Part {
            role: role.to_string(),
            file,
            bytes: bytes.len() as u64,
            crc32: crc32(bytes),
        });
    }
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| Error::invalid(e.to_string()))?;
    crate::safe_file::write(&dir.join(MANIFEST), text.as_bytes())?;
    remove_stale_parts(dir, &manifest);
    Ok(())
}

/// Parts of earlier updates are no longer referenced; failing to remove one only costs space.
fn remove_stale_parts(dir: &Path, manifest: &Manifest) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_part = manifest.parts.iter().any(|p| {
            name.starts_with(&format!("{}-", p.role)) && name.ends_with(&p.file[p.file.len() - 4..])
        });
        if is_part && !manifest.parts.iter().any(|p| p.file == name) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// A loaded checkpoint: its update counter and each part's path and bytes by role.
pub struct Loaded {
    pub update: u64,
    pub parts: HashMap<String, (PathBuf, Vec<u8>)>,
}

impl Loaded {
    /// The part `role`, or a format error naming the manifest.
    pub fn part(&self, dir: &Path, role: &str) -> Result<&(PathBuf, Vec<u8>)> {
        self.parts.get(role).ok_or_else(|| {
            Error::format(
                &dir.join(MANIFEST),
                format!("the manifest lists no {role} part"),
            )
        })
    }
}

/// Reads the manifest of `dir` and every part it names, checking sizes and checksums.
pub fn load(dir: &Path) -> Result<Loaded> {
    let path = dir.join(MANIFEST);
    if !path.exists() {
        return Err(Error::io(&path, "no checkpoint to resume from"));
    }
    let text = read_file::read_text(&path, read_file::MAX_CONFIG_BYTES, "checkpoint manifest")?;
    let manifest: Manifest =
        serde_json::from_str(&text).map_err(|e| Error::format(&path, e.to_string()))?;
    if manifest.format != FORMAT || manifest.version != VERSION {
        return Err(Error::format(
            &path,
            format!(
                "format {:?} version {} is not {FORMAT:?} version {VERSION}",
                manifest.format, manifest.version
            ),
        ));
    }
    let mut parts = HashMap::new();
    for part in &manifest.parts {
        if part.file.contains(['/', '\\']) || part.file.starts_with('.') {
            return Err(Error::format(
                &path,
                format!("part file {:?} is not a plain name", part.file),
            ));
        }
        let file = dir.join(&part.file);
        // The manifest's size bounds the read, before anything is allocated.
        if part.bytes > read_file::MAX_STATE_BYTES {
            return Err(Error::format(
                &path,
                format!(
                    "part {:?} claims {} bytes, more than the limit of {}",
                    part.file,
                    part.bytes,
                    read_file::MAX_STATE_BYTES
                ),
            ));
        }
        // A regular file of another size is a part of another update, not one too large to read.
        let on_disk = std::fs::metadata(&file)
            .ok()
            .filter(|m| m.is_file())
            .map(|m| m.len());
        let mismatch = |found: String| {
            Error::format(
                &file,
                format!(
                    "does not match the manifest of update {} ({found}; the manifest says {} bytes, {}): the checkpoint is damaged or mixed from different updates",
                    manifest.update, part.bytes, part.crc32
                ),
            )
        };
        if let Some(n) = on_disk.filter(|&n| n != part.bytes) {
            return Err(mismatch(format!("{n} bytes")));
        }
        let bytes = read_file::read(&file, part.bytes, "checkpoint part")?;
        if bytes.len() as u64 != part.bytes || crc32(&bytes) != part.crc32 {
            return Err(mismatch(format!(
                "{} bytes, CRC-32 {}",
                bytes.len(),
                crc32(&bytes)
            )));
        }
        parts.insert(part.role.clone(), (file, bytes));
    }
    Ok(Loaded {
        update: manifest.update,
        parts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_replaces_old_parts_and_detects_damage() {
        let dir = std::env::temp_dir().join(format!("aero-manifest-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        save(
            &dir,
            1,
            &[("trainer", "ckpt", b"one"), ("state", "json", b"{}")],
        )
        .unwrap();
        save(
            &dir,
            2,
            &[("trainer", "ckpt", b"two"), ("state", "json", b"[]")],
        )
        .unwrap();
        let loaded = load(&dir).unwrap();
        assert_eq!(loaded.update, 2);
        assert_eq!(loaded.part(&dir, "trainer").unwrap().1, b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3);
        // A part from another update under the current name.
        std::fs::write(dir.join(part_file("trainer", 2, "ckpt")), b"one").unwrap();
        let err = load(&dir).err().unwrap().to_string();
        assert!(err.contains("does not match the manifest"), "{err}");
    }
}
