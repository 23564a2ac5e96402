//! `DesignTrainer`: PPO over parallel design environments. It owns the training loop, the best
//! design so far and the checkpoint, for both `aero train` and the C trainer, so the two train
//! and resume alike.

use std::path::Path;

use super::config::DesignConfig;
use super::env::{BestDesign, DesignEnv, EpisodeSummary};
use super::preset::check_envs;
use super::search::{keep_top, TOP_KEPT};
use crate::model::VoxelModel;
use crate::rl::{Policy, Trainer, TrainerConfig, UpdateStats};
use crate::tunnel::Metrics;
use crate::Result;

/// PPO on `envs` design environments of one model.
///
/// The best design is the best of the environments' own bests (each keeps its best across
/// episodes, and the checkpoint holds them), so a resumed trainer knows the same best as the
/// one that saved it.
pub struct DesignTrainer {
    trainer: Trainer<DesignEnv>,
    /// The model's heights, m, `[ny][nx]`: the "best" design before any improvement.
    original: Vec<f32>,
    /// Episodes that finished in the last update.
    finished: Vec<EpisodeSummary>,
}

impl DesignTrainer {
    /// A trainer over `envs` environments of `model` (1..=[`super::MAX_ENVS`]). One lattice reference run serves
    /// every environment (see [`DesignEnv::sharing`]); `env_seed` salts the environments' tunnel
    /// seeds and `seed` the policy's initial weights and sampling.
    pub fn new(
        model: &VoxelModel,
        design: &DesignConfig,
        config: TrainerConfig,
        envs: usize,
        env_seed: u64,
        seed: u64,
    ) -> Result<DesignTrainer> {
        check_envs(envs)?;
        let first = DesignEnv::new(model, design, env_seed)?;
        let mut all: Vec<DesignEnv> = (1..envs).map(|_| first.sharing(env_seed)).collect();
        all.insert(0, first);
        Ok(DesignTrainer {
            trainer: Trainer::new(config, all, seed)?,
            original: model.heights().to_vec(),
            finished: Vec::new(),
        })
    }

    /// Runs PPO updates until `steps` more environment steps are done (whole updates, so it
    /// may overshoot by less than one buffer). After every update `observer` sees the trainer
    /// and the update's statistics; returning false stops early. Returns whether all steps ran.
    pub fn train(
        &mut self,
        steps: u64,
        observer: &mut dyn FnMut(&DesignTrainer, &UpdateStats) -> bool,
    ) -> Result<bool> {
        let target = self.trainer.env_steps().saturating_add(steps);
        while self.trainer.env_steps() < target {
            let stats = self.trainer.update_once()?;
            self.finished.clear();
            for env in self.trainer.envs_mut() {
                self.finished.extend(env.drain_completed());
            }
            if !observer(self, &stats) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The episodes that finished in the last update, environment by environment.
    pub fn finished_episodes(&self) -> &[EpisodeSummary] {
        &self.finished
    }

    /// The best design seen by any environment (None before the first improvement).
    pub fn best(&self) -> Option<&BestDesign> {
        let mut best: Option<&BestDesign> = None;
        for b in self.trainer.envs().iter().filter_map(|e| e.best()) {
            if best.is_none_or(|current| b.improvement > current.improvement) {
                best = Some(b);
            }
        }
        best
    }

    /// Heights of the best design, or of the original while nothing better was found, m.
    pub fn best_heights(&self) -> &[f32] {
        self.best().map_or(&self.original, |b| &b.heights)
    }

    /// The environments' best designs, distinct and best first (at most [`TOP_KEPT`]), for
    /// re-ranking.
    pub fn candidates(&self) -> Vec<BestDesign> {
        let mut top = Vec::new();
        for b in self.trainer.envs().iter().filter_map(|e| e.best()) {
            keep_top(&mut top, b, TOP_KEPT);
        }
        top
    }

    /// Tunnel evaluations the environments made since they were created or restored.
    pub fn evaluations(&self) -> u64 {
        self.trainer.envs().iter().map(|e| e.evaluations()).sum()
    }

    /// Metrics of the first environment's current design (N, J, voxel units).
    pub fn metrics(&self) -> &Metrics {
        self.trainer.envs()[0].metrics()
    }

    /// Environment steps taken so far (all environments).
    pub fn env_steps(&self) -> u64 {
        self.trainer.env_steps()
    }

    /// PPO updates done so far.
    pub fn updates(&self) -> u64 {
        self.trainer.updates()
    }

    /// A copy of the current policy.
    pub fn policy(&self) -> Policy {
        self.trainer.policy()
    }

    /// The checkpoint: policy, optimiser, normaliser, random streams and every environment's
    /// state (its best design included), as bytes.
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>> {
        self.trainer.checkpoint_bytes()
    }

    /// Writes [`Self::checkpoint_bytes`] to `path` safely (temporary file, then rename).
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        self.trainer.save_checkpoint(path)
    }

    /// Restores a checkpoint read from `path` (named in errors); resuming then continues
    /// exactly as the saved trainer would have.
    pub fn load_checkpoint_bytes(&mut self, path: &Path, bytes: Vec<u8>) -> Result<()> {
        self.trainer.load_checkpoint_bytes(path, bytes)?;
        self.finished.clear();
        Ok(())
    }

    /// [`Self::load_checkpoint_bytes`] from the file at `path`.
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<()> {
        let bytes = crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "checkpoint")?;
        self.load_checkpoint_bytes(path, bytes)
    }
}
