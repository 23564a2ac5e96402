//! `DesignEnv`: the wind-tunnel design environment PPO trains on.

use serde::{Deserialize, Serialize};

use super::config::{DesignConfig, EnvConfig};
use super::grid::ControlGrid;
use super::measure::{design_domain_height, training_seed, Probe};
use super::objective::{Objective, Ratios};
use super::snapshot::{truncated, Reader, Writer};
use crate::model::VoxelModel;
use crate::rl::{ActionSpace, Env, Transition};
use crate::tunnel::Metrics;
use crate::{Error, Result};

/// Extra observation values after the `K` cell offsets: drag, KE, VCC and H_s ratios and the
/// elapsed fraction of the episode.
pub const OBSERVATION_EXTRAS: usize = 5;

/// The best design seen (by the objective's improvement under common random numbers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestDesign {
    /// `Φ − Φ₀` under the seed it was measured with (dimensionless; > 0 is better).
    pub improvement: f64,
    /// Cell offsets, voxels.
    pub offsets: Vec<f32>,
    /// Column heights, m, `[ny][nx]`.
    pub heights: Vec<f32>,
    /// Ratios to the original under the same seed.
    pub ratios: Ratios,
    /// Tunnel seed of the measurement.
    pub seed: u64,
}

impl BestDesign {
    /// Keep `other` when it is better than `self`.
    pub fn keep_better(best: &mut Option<BestDesign>, other: &BestDesign) {
        let better = match best {
            Some(b) => other.improvement > b.improvement,
            None => true,
        };
        if better {
            *best = Some(other.clone());
        }
    }
}

/// What one finished episode achieved (its final design).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Final design's ratios to the original.
    pub ratios: Ratios,
    /// Final design's metrics.
    pub metrics: Metrics,
    /// Final design's `Φ − Φ₀` (= the undiscounted episode return).
    pub improvement: f64,
}

/// The design environment: actions move control cells, each step is one tunnel evaluation
/// under the episode's tunnel seed, the reward is the change of the potential `Φ`.
///
/// Used by one thread at a time.
pub struct DesignEnv {
    config: EnvConfig,
    objective: Objective,
    grid: ControlGrid,
    probe: Probe,
    seed_salt: u64,
    offsets: Vec<f32>,
    heights: Vec<f32>,
    episode_seed: u64,
    original: Metrics,
    original_seed: Option<u64>,
    metrics: Metrics,
    ratios: Ratios,
    potential: f64,
    elapsed: usize,
    started: bool,
    best: Option<BestDesign>,
    completed: Vec<EpisodeSummary>,
}

impl DesignEnv {
    /// Another environment like this one (same car, settings and lattice reference run),
    /// fresh, with its own tunnel.
    pub fn sharing(&self, seed_salt: u64) -> DesignEnv {
        DesignEnv::fresh(
            self.config.clone(),
            self.objective,
            self.grid.clone(),
            self.probe.share(),
            seed_salt,
        )
    }

    /// An environment for `model` with the env, objective and tunnel of `config`.
    /// `seed_salt` separates the tunnel seeds of different runs.
    pub fn new(model: &VoxelModel, config: &DesignConfig, seed_salt: u64) -> Result<DesignEnv> {
        config.env.validate()?;
        config.objective.validate()?;
        let grid = ControlGrid::new(model, config.env.grid_x, config.env.grid_y)?;
        let domain = design_domain_height(model, &config.env);
        let probe = Probe::new(model, &config.tunnel, domain)?;
        Ok(DesignEnv::fresh(
            config.env.clone(),
            config.objective,
            grid,
            probe,
            seed_salt,
        ))
    }

    /// An environment before its first reset.
    fn fresh(
        config: EnvConfig,
        objective: Objective,
        grid: ControlGrid,
        probe: Probe,
        seed_salt: u64,
    ) -> DesignEnv {
        DesignEnv {
            offsets: vec![0.0; grid.cells()],
            heights: probe.model().heights().to_vec(),
            config,
            objective,
            grid,
            probe,
            seed_salt,
            episode_seed: 0,
            original: Metrics::default(),
            original_seed: None,
            metrics: Metrics::default(),
            ratios: Ratios::ONE,
            potential: 0.0,
            elapsed: 0,
            started: false,
            best: None,
            completed: Vec::new(),
        }
    }

    /// The original car.
    pub fn model(&self) -> &VoxelModel {
        self.probe.model()
    }
    /// The control grid.
    pub fn grid(&self) -> &ControlGrid {
        &self.grid
    }
    /// The objective.
    pub fn objective(&self) -> &Objective {
        &self.objective
    }
    /// Current column heights, m, `[ny][nx]`.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }
    /// Current cell offsets, voxels.
    pub fn offsets(&self) -> &[f32] {
        &self.offsets
    }
    /// Metrics of the current design (the original's right after `reset`).
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }
    /// Metrics of the original design under the current episode's tunnel seed.
    pub fn original_metrics(&self) -> &Metrics {
        &self.original
    }
    /// Ratios of the current design to the original.
    pub fn ratios(&self) -> &Ratios {
        &self.ratios
    }
    /// Steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.elapsed
    }
    /// Tunnel evaluations so far (steps plus one original per episode seed).
    pub fn evaluations(&self) -> u64 {
        self.probe.evaluations()
    }
    /// The best design seen by this environment.
    pub fn best(&self) -> Option<&BestDesign> {
        self.best.as_ref()
    }
    /// Summaries of the episodes finished since the last call (oldest first).
    pub fn drain_completed(&mut self) -> Vec<EpisodeSummary> {
        std::mem::take(&mut self.completed)
    }

    fn write_observation(&self, observation: &mut [f32]) {
        let k = self.offsets.len();
        for (o, &off) in observation[..k].iter_mut().zip(&self.offsets) {
            let bound = if off >= 0.0 {
                self.config.max_add
            } else {
                self.config.max_cut
            };
            *o = if bound > 0.0 { off / bound } else { 0.0 };
        }
        observation[k] = self.ratios.drag as f32;
        observation[k + 1] = self.ratios.kinetic_energy as f32;
        observation[k + 2] = self.ratios.collision_count as f32;
        observation[k + 3] = self.ratios.heightmap_sum as f32;
        observation[k + 4] = self.elapsed as f32 / self.config.time_horizon as f32;
    }

    fn check_observation(&self, observation: &[f32]) -> Result<()> {
        if observation.len() != self.observation_size() {
            return Err(Error::invalid(format!(
                "observation buffer has {} values, expected {}",
                observation.len(),
                self.observation_size()
            )));
        }
        Ok(())
    }
}

/// Tag at the start of a snapshot (format version 1).
const SNAPSHOT_TAG: u64 = 0x4145_524F_4445_5631;

fn write_best(w: &mut Writer, best: &Option<BestDesign>) {
    match best {
        None => w.u64(0),
        Some(b) => {
            w.u64(1);
            w.f64(b.improvement);
            w.f32s(&b.offsets);
            w.f32s(&b.heights);
            w.ratios(&b.ratios);
            w.u64(b.seed);
        }
    }
}

fn read_best(r: &mut Reader, cells: usize, columns: usize) -> Result<Option<BestDesign>> {
    match r.u64()? {
        0 => Ok(None),
        1 => Ok(Some(BestDesign {
            improvement: r.f64()?,
            offsets: r.f32s(cells)?,
            heights: r.f32s(columns)?,
            ratios: r.ratios()?,
            seed: r.u64()?,
        })),
        _ => Err(truncated()),
    }
}

fn write_summary(w: &mut Writer, s: &EpisodeSummary) {
    w.ratios(&s.ratios);
    w.metrics(&s.metrics);
    w.f64(s.improvement);
}

fn read_summary(r: &mut Reader) -> Result<EpisodeSummary> {
    Ok(EpisodeSummary {
        ratios: r.ratios()?,
        metrics: r.metrics()?,
        improvement: r.f64()?,
    })
}

impl Env for DesignEnv {
    fn save_state(&self) -> Option<Vec<u8>> {
        let mut w = Writer::default();
        w.u64(SNAPSHOT_TAG);
        w.f32s(&self.offsets);
        w.f32s(&self.heights);
        w.u64(self.episode_seed);
        w.metrics(&self.original);
        w.u64(self.original_seed.map_or(0, |_| 1));
        w.u64(self.original_seed.unwrap_or(0));
        w.metrics(&self.metrics);
        w.ratios(&self.ratios);
        w.f64(self.potential);
        w.u64(self.elapsed as u64);
        w.u64(self.started as u64);
        write_best(&mut w, &self.best);
        w.u64(self.completed.len() as u64);
        for c in &self.completed {
            write_summary(&mut w, c);
        }
        Some(w.0)
    }

    fn load_state(&mut self, state: &[u8]) -> Result<()> {
        let mut r = Reader::new(state);
        if r.u64()? != SNAPSHOT_TAG {
            return Err(Error::invalid("not a design environment snapshot"));
        }
        let cells = self.offsets.len();
        let columns = self.heights.len();
        let offsets = r.f32s(cells)?;
        let heights = r.f32s(columns)?;
        let episode_seed = r.u64()?;
        let original = r.metrics()?;
        let has_original = r.u64()? == 1;
        let original_seed = r.u64()?;
        let metrics = r.metrics()?;
        let ratios = r.ratios()?;
        let potential = r.f64()?;
        let elapsed = r.u64()? as usize;
        let started = r.u64()? == 1;
        let best = read_best(&mut r, cells, columns)?;
        let n = r.u64()? as usize;
        let completed = (0..n.min(1 << 20))
            .map(|_| read_summary(&mut r))
            .collect::<Result<Vec<_>>>()?;
        r.finish()?;
        self.offsets = offsets;
        self.heights = heights;
        self.episode_seed = episode_seed;
        self.original = original;
        self.original_seed = has_original.then_some(original_seed);
        self.metrics = metrics;
        self.ratios = ratios;
        self.potential = potential;
        self.elapsed = elapsed;
        self.started = started;
        self.best = best;
        self.completed = completed;
        Ok(())
    }

    fn observation_size(&self) -> usize {
        self.grid.cells() + OBSERVATION_EXTRAS
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous(self.grid.cells())
    }

    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> Result<()> {
        self.check_observation(observation)?;
        self.episode_seed = training_seed(self.seed_salt, seed);
        self.offsets.iter_mut().for_each(|o| *o = 0.0);
        self.heights.copy_from_slice(self.probe.model().heights());
        if self.original_seed != Some(self.episode_seed) {
            let original_heights = self.probe.model().heights().to_vec();
            self.original = self.probe.measure(&original_heights, self.episode_seed)?;
            self.original_seed = Some(self.episode_seed);
        }
        self.metrics = self.original;
        self.ratios = Ratios::ONE;
        self.potential = self.objective.potential(&self.ratios);
        self.elapsed = 0;
        self.started = true;
        self.write_observation(observation);
        Ok(())
    }

    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> Result<Transition> {
        if !self.started {
            return Err(Error::invalid("design env: step before reset"));
        }
        self.check_observation(observation)?;
        if action.len() != self.offsets.len() {
            return Err(Error::invalid(format!(
                "action has {} values, expected {} (one per control cell)",
                action.len(),
                self.offsets.len()
            )));
        }
        if let Some(k) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(format!(
                "action value {k} is {}; actions must be finite",
                action[k]
            )));
        }
        let (lo, hi) = (-self.config.max_cut, self.config.max_add);
        for (off, &a) in self.offsets.iter_mut().zip(action) {
            *off = (*off + a.clamp(-1.0, 1.0) * self.config.max_step).clamp(lo, hi);
        }
        let model = self.probe.model();
        self.grid.apply(
            model.heights(),
            &self.offsets,
            model.voxel_size(),
            &mut self.heights,
        );
        self.metrics = self.probe.measure(&self.heights, self.episode_seed)?;
        self.ratios = Ratios::of(&self.metrics, &self.original);
        let model = self.probe.model();
        let potential = self
            .objective
            .design_potential(&self.ratios, &self.heights, model);
        let reward = potential - self.potential;
        self.potential = potential;
        self.elapsed += 1;
        let improvement = potential - self.objective.potential(&Ratios::ONE);
        if !improvement.is_finite() {
            return Err(Error::Numerical(format!(
                "design objective is {improvement} (metrics {:?})",
                self.metrics
            )));
        }
        let candidate_better = match &self.best {
            Some(b) => improvement > b.improvement,
            None => true,
        };
        if candidate_better {
            self.best = Some(BestDesign {
                improvement,
                offsets: self.offsets.clone(),
                heights: self.heights.clone(),
                ratios: self.ratios,
                seed: self.episode_seed,
            });
        }
        let truncated = self.elapsed >= self.config.time_horizon;
        if truncated {
            self.completed.push(EpisodeSummary {
                ratios: self.ratios,
                metrics: self.metrics,
                improvement,
            });
        }
        self.write_observation(observation);
        Ok(Transition {
            reward: reward as f32,
            terminated: false,
            truncated,
        })
    }
}
