//! Safetensors files of named f32/u8 tensors plus string metadata, written atomically and
//! carrying a CRC-32 of their content (metadata entry `checksum`), so a damaged file is a
//! clear error rather than wrong weights.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, Metadata, SafeTensors, TensorView};

/// Metadata entry holding the content checksum (8 hex digits).
const CHECKSUM_KEY: &str = "checksum";

/// CRC-32 over the metadata (except the checksum itself) and every tensor's name, type,
/// shape and bytes, in name order: everything the loaders read.
fn content_checksum<'a>(
    metadata: impl Iterator<Item = (&'a String, &'a String)>,
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], &'a [u8])>,
) -> String {
    let mut hasher = crc32fast::Hasher::new();
    let mut meta: Vec<_> = metadata.filter(|(k, _)| *k != CHECKSUM_KEY).collect();
    meta.sort();
    for (k, v) in meta {
        for part in [k.as_bytes(), b"\0", v.as_bytes(), b"\0"] {
            hasher.update(part);
        }
    }
    let mut tensors: Vec<_> = tensors.collect();
    tensors.sort_by(|a, b| a.0.cmp(b.0));
    for (name, dtype, shape, bytes) in tensors {
        hasher.update(name.as_bytes());
        hasher.update(format!("\0{dtype:?}{shape:?}\0").as_bytes());
        hasher.update(bytes);
    }
    format!("{:08x}", hasher.finalize())
}

/// Collects tensors and metadata, then writes one safetensors file.
#[derive(Default)]
pub(crate) struct TensorWriter {
    tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)>,
    metadata: HashMap<String, String>,
}

impl TensorWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Add an f32 tensor of `shape` (little-endian on disk).
    pub fn f32(&mut self, name: impl Into<String>, shape: &[usize], values: &[f32]) {
        debug_assert_eq!(shape.iter().product::<usize>(), values.len());
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.tensors
            .push((name.into(), Dtype::F32, shape.to_vec(), bytes));
    }

    /// Add a byte tensor (1-D).
    pub fn bytes(&mut self, name: impl Into<String>, values: &[u8]) {
        self.tensors
            .push((name.into(), Dtype::U8, vec![values.len()], values.to_vec()));
    }

    /// Add a metadata entry.
    pub fn meta(&mut self, key: &str, value: impl Into<String>) {
        self.metadata.insert(key.to_string(), value.into());
    }

    /// Serialise to bytes, with the content checksum added to the metadata.
    pub fn to_bytes(&self) -> crate::Result<Vec<u8>> {
        let mut metadata = self.metadata.clone();
        let checksum = content_checksum(
            self.metadata.iter(),
            self.tensors
                .iter()
                .map(|(n, d, s, b)| (n.as_str(), *d, s.as_slice(), b.as_slice())),
        );
        metadata.insert(CHECKSUM_KEY.to_string(), checksum);
        let views = self
            .tensors
            .iter()
            .map(|(name, dtype, shape, bytes)| {
                TensorView::new(*dtype, shape.clone(), bytes).map(|v| (name.clone(), v))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| crate::Error::invalid(format!("tensor layout: {e}")))?;
        safetensors::serialize(views, Some(metadata))
            .map_err(|e| crate::Error::invalid(format!("safetensors serialisation: {e}")))
    }

    /// Write to `path` atomically: a temporary file in the same directory, then a rename.
    pub fn write_atomic(&self, path: &Path) -> crate::Result<()> {
        let bytes = self.to_bytes()?;
        write_atomic(path, &bytes)
    }
}

/// Write `bytes` to `path` with [`crate::safe_file::write`].
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> crate::Result<()> {
    crate::safe_file::write(path, bytes)
}

/// A parsed safetensors file.
pub(crate) struct TensorReader {
    path: std::path::PathBuf,
    bytes: Vec<u8>,
    header_len: usize,
    metadata: Metadata,
}

impl TensorReader {
    /// Read and validate `path`.
    pub fn open(path: &Path) -> crate::Result<Self> {
        let bytes = crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "policy file")?;
        Self::from_bytes(path, bytes)
    }

    /// Validate `bytes` read from `path`: the safetensors layout, and the content checksum
    /// when the file has one (files written before checksums existed have none).
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> crate::Result<Self> {
        let parsed = SafeTensors::deserialize(&bytes).map_err(|e| {
            crate::Error::format(path, format!("not a valid safetensors file: {e}"))
        })?;
        let (header_len, metadata) = SafeTensors::read_metadata(&bytes).map_err(|e| {
            crate::Error::format(path, format!("not a valid safetensors file: {e}"))
        })?;
        let entries = metadata.metadata().clone().unwrap_or_default();
        if let Some(stored) = entries.get(CHECKSUM_KEY) {
            let tensors = parsed.tensors();
            let actual = content_checksum(
                entries.iter(),
                tensors
                    .iter()
                    .map(|(n, v)| (n.as_str(), v.dtype(), v.shape(), v.data())),
            );
            if *stored != actual {
                return Err(crate::Error::format(
                    path,
                    format!(
                        "checksum mismatch (stored {stored}, content {actual}): the file is damaged"
                    ),
                ));
            }
        }
        Ok(TensorReader {
            path: path.to_path_buf(),
            bytes,
            header_len,
            metadata,
        })
    }

    fn err(&self, message: impl Into<String>) -> crate::Error {
        crate::Error::format(&self.path, message)
    }

    /// Metadata value for `key`.
    pub fn meta(&self, key: &str) -> crate::Result<&str> {
        self.metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get(key))
            .map(String::as_str)
            .ok_or_else(|| self.err(format!("metadata entry {key:?} is missing")))
    }

    /// Whether the file carries a content checksum (it was verified on open).
    pub fn has_checksum(&self) -> bool {
        self.metadata
            .metadata()
            .as_ref()
            .is_some_and(|m| m.contains_key(CHECKSUM_KEY))
    }

    /// Metadata value parsed with `FromStr`.
    pub fn meta_parse<T: std::str::FromStr>(&self, key: &str) -> crate::Result<T> {
        let text = self.meta(key)?;
        text.parse()
            .map_err(|_| self.err(format!("metadata entry {key:?} = {text:?} is not valid")))
    }

    /// Metadata value as JSON.
    pub fn meta_json<T: serde::de::DeserializeOwned>(&self, key: &str) -> crate::Result<T> {
        let text = self.meta(key)?;
        serde_json::from_str(text)
            .map_err(|e| self.err(format!("metadata entry {key:?} is not valid: {e}")))
    }

    fn raw(&self, name: &str, dtype: Dtype, shape: &[usize]) -> crate::Result<&[u8]> {
        let info = self
            .metadata
            .info(name)
            .ok_or_else(|| self.err(format!("tensor {name:?} is missing")))?;
        if info.dtype != dtype {
            return Err(self.err(format!(
                "tensor {name:?} has type {:?}, expected {dtype:?}",
                info.dtype
            )));
        }
        if info.shape != shape {
            return Err(self.err(format!(
                "tensor {name:?} has shape {:?}, expected {shape:?}",
                info.shape
            )));
        }
        let (start, end) = info.data_offsets;
        let base = 8 + self.header_len;
        self.bytes
            .get(base + start..base + end)
            .ok_or_else(|| self.err(format!("tensor {name:?} runs past the end of the file")))
    }

    /// Whether a tensor named `name` exists.
    pub fn has(&self, name: &str) -> bool {
        self.metadata.info(name).is_some()
    }

    /// An f32 tensor that must have `shape`.
    pub fn f32(&self, name: &str, shape: &[usize]) -> crate::Result<Vec<f32>> {
        let raw = self.raw(name, Dtype::F32, shape)?;
        Ok(raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// A 1-D byte tensor of any length.
    pub fn bytes(&self, name: &str) -> crate::Result<Vec<u8>> {
        let info = self
            .metadata
            .info(name)
            .ok_or_else(|| self.err(format!("tensor {name:?} is missing")))?;
        let len = info.shape.first().copied().unwrap_or(0);
        if info.shape.len() != 1 {
            return Err(self.err(format!("tensor {name:?} must be 1-D")));
        }
        Ok(self.raw(name, Dtype::U8, &[len])?.to_vec())
    }
}
