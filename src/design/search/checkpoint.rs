//! Checkpoints of an ask/tell search: what it was started with (to check a resume against)
//! and the metrics told for each batch. Loading replays those batches through a fresh
//! search, so a resumed search continues exactly where the saved one stood.
//!
//! Layout (little-endian): the magic `AEROSRCH`, the format version, the search's identity
//! as JSON (method, budget, seed, step size, design settings, car), the batches (count, then
//! per batch its metrics), and a CRC-32 of everything before it.

use std::path::Path;

use serde::Serialize;

use super::ask_tell::Search;
use crate::design::config::DesignConfig;
use crate::design::method::Method;
use crate::design::snapshot::{Reader, Writer};
use crate::model::VoxelModel;
use crate::tunnel::Metrics;
use crate::{Error, Result};

const MAGIC: &[u8; 8] = b"AEROSRCH";
const VERSION: u64 = 1;

/// Most batches a checkpoint may hold (a guard against a corrupt count).
const MAX_BATCHES: u64 = 1 << 24;

/// Most designs in one batch of a checkpoint.
const MAX_BATCH_DESIGNS: u64 = 1 << 20;

/// What makes two searches the same one.
#[derive(Serialize)]
struct Identity<'a> {
    method: Method,
    budget: u64,
    seed: u64,
    sigma_bits: u64,
    config: &'a DesignConfig,
    nx: usize,
    ny: usize,
    voxel_size_bits: u32,
    /// CRC-32 of the column heights' bits.
    heights_crc: u32,
    /// CRC-32 of the earlier result a continued search started from (absent for a fresh
    /// search, so its identity reads as before).
    #[serde(skip_serializing_if = "Option::is_none")]
    start_crc: Option<u32>,
}

fn identity(search: &Search) -> Result<String> {
    identity_of(
        search.model(),
        search.config(),
        search.method(),
        search.budget(),
        search.seed(),
        search.sigma(),
        search.start_crc(),
    )
}

fn identity_of(
    model: &VoxelModel,
    config: &DesignConfig,
    method: Method,
    budget: u64,
    seed: u64,
    sigma: f64,
    start_crc: Option<u32>,
) -> Result<String> {
    let mut crc = crc32fast::Hasher::new();
    for h in model.heights() {
        crc.update(&h.to_bits().to_le_bytes());
    }
    let id = Identity {
        method,
        budget,
        seed,
        sigma_bits: sigma.to_bits(),
        config,
        nx: model.nx(),
        ny: model.ny(),
        voxel_size_bits: model.voxel_size().to_bits(),
        heights_crc: crc.finalize(),
        start_crc,
    };
    serde_json::to_string(&id).map_err(|e| Error::invalid(format!("search identity: {e}")))
}

fn write_metrics(w: &mut Writer, m: &Metrics) {
    w.metrics(m);
    w.f64(m.reynolds_number);
    w.u64(m.lattice_steps);
    w.u64(u64::from(m.converged));
}

fn read_metrics(r: &mut Reader) -> Result<Metrics> {
    let mut m = r.metrics()?;
    m.reynolds_number = r.f64()?;
    m.lattice_steps = r.u64()?;
    m.converged = r.u64()? != 0;
    Ok(m)
}

fn corrupt(source: &Path, what: &str) -> Error {
    Error::format(source, format!("search checkpoint: {what}"))
}

impl Search {
    /// The search as checkpoint bytes ([`Self::restore`] reads them).
    pub fn checkpoint(&self) -> Result<Vec<u8>> {
        if self.start_crc().is_some() {
            return Err(Error::invalid(
                "a search continued from an earlier result has no checkpoint of its own",
            ));
        }
        self.state_bytes()
    }

    /// The checkpoint bytes of any search, a continued one too (its start is part of its
    /// identity, so only [`Self::replay_state`] on the same continued search reads them).
    pub(crate) fn state_bytes(&self) -> Result<Vec<u8>> {
        let id = identity(self)?;
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        w.u64(VERSION);
        w.u64(id.len() as u64);
        w.0.extend_from_slice(id.as_bytes());
        w.u64(self.told().len() as u64);
        for batch in self.told() {
            w.u64(batch.len() as u64);
            for m in batch {
                write_metrics(&mut w, m);
            }
        }
        let crc = crc32fast::hash(&w.0);
        w.u64(u64::from(crc));
        Ok(w.0)
    }

    /// Writes [`Self::checkpoint`] to `path` (atomically: a crash leaves the previous file).
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::safe_file::write(path, &self.checkpoint()?)
    }

    /// The search `Search::new(model, config, method, budget, seed)` after the batches of
    /// checkpoint `bytes`, which must come from that same search (else an error says so).
    pub fn restore(
        model: &VoxelModel,
        config: &DesignConfig,
        method: Method,
        budget: u64,
        seed: u64,
        bytes: &[u8],
    ) -> Result<Search> {
        restore_from(
            model,
            config,
            method,
            budget,
            seed,
            bytes,
            Path::new("<bytes>"),
        )
    }

    /// [`Self::restore`] from the file at `path`.
    pub fn load(
        model: &VoxelModel,
        config: &DesignConfig,
        method: Method,
        budget: u64,
        seed: u64,
        path: &Path,
    ) -> Result<Search> {
        let bytes =
            crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "search state")?;
        restore_from(model, config, method, budget, seed, &bytes, path)
    }
}

fn restore_from(
    model: &VoxelModel,
    config: &DesignConfig,
    method: Method,
    budget: u64,
    seed: u64,
    bytes: &[u8],
    source: &Path,
) -> Result<Search> {
    Search::new(model, config, method, budget, seed)?.replay_state(bytes, source)
}

impl Search {
    /// This fresh search (or continued one, as it was made) after the batches of checkpoint
    /// `bytes` read from `source`, which must come from the same search.
    pub(crate) fn replay_state(mut self, bytes: &[u8], source: &Path) -> Result<Search> {
        if self.batches() > 0 {
            return Err(Error::invalid(
                "a checkpoint replays into a search that has told nothing yet",
            ));
        }
        replay_into(&mut self, bytes, source)?;
        Ok(self)
    }
}

fn replay_into(search: &mut Search, bytes: &[u8], source: &Path) -> Result<()> {
    if bytes.len() < MAGIC.len() + 16 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(corrupt(source, "not an aero search checkpoint"));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    if stored != u64::from(crc32fast::hash(body)) {
        return Err(corrupt(
            source,
            "checksum mismatch (truncated or damaged file)",
        ));
    }
    let mut r = Reader::new(&body[MAGIC.len()..]);
    let version = r.u64()?;
    if version != VERSION {
        return Err(corrupt(
            source,
            &format!("format version {version}; this library reads {VERSION}"),
        ));
    }
    let id_len = r.u64()? as usize;
    let id_bytes = r.take(id_len)?;
    let expected = identity(search)?;
    if id_bytes != expected.as_bytes() {
        return Err(Error::invalid(
            "the checkpoint belongs to another search (different car, design settings, \
                 method, budget or seed)",
        ));
    }
    let batches = r.u64()?;
    if batches > MAX_BATCHES {
        return Err(corrupt(source, &format!("{batches} batches")));
    }
    for k in 0..batches {
        let n = r.u64()?;
        if n > MAX_BATCH_DESIGNS {
            return Err(corrupt(source, &format!("batch {k} has {n} designs")));
        }
        let metrics = (0..n)
            .map(|_| read_metrics(&mut r))
            .collect::<Result<Vec<_>>>()?;
        if search.ask()?.is_none() {
            return Err(corrupt(
                source,
                &format!("batch {k} is beyond the end of the search"),
            ));
        }
        search.tell(&metrics)?;
    }
    r.finish()?;
    Ok(())
}
