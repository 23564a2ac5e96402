//! The wind tunnel: the particle solvers (free and collisional) and the lattice-Boltzmann
//! solver behind one front.
//!
//! A [`Tunnel`] owns the per-simulation state for one car: its own copy of the column heights
//! (so a design loop can edit them), the last [`Metrics`], the collision heat map and, for
//! frame-by-frame hosts, the live particles of the stepped simulation; with the lattice
//! solver, the lattice itself, kept between runs so a design edit starts from the last flow.
//! One tunnel is used by one thread at a time; the [`VoxelModel`] it was built from may be
//! shared by many.

mod body;
mod def;
mod drag_breakdown;
mod flight;
mod lattice_run;
mod lattice_tunnel;
mod layout;
mod metrics;
mod particle_collisions;
mod scene;
mod smooth;
mod solve;
mod surface_probes;
mod vec3;
mod voxel;
mod walk;

pub use def::{
    FarField, Solver, Surface, TunnelDef, WallModel, AIR_SPEED_RANGE_MPH, LATTICE_SPEED_RANGE,
    MAX_AIR_DENSITY, MAX_BURSTS, MAX_COLLISIONAL_PARTICLES, MAX_LATTICE_CELLS_PER_VOXEL,
    MAX_MARGIN, MAX_PARTICLES, MAX_PARTICLE_FLIGHTS, MAX_RADIUS_VOXELS, MAX_THREADS, MPH,
};
pub use drag_breakdown::DragBreakdown;
pub use lattice_run::{FlowPlane, FlowState};
pub use lattice_tunnel::{LatticeProgress, AIR_VISCOSITY, MIN_MARGINS};
pub use layout::{FaceRule, Faces, LatticeLayout};
pub use metrics::Metrics;

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

use crate::model::VoxelModel;
use crate::{Error, Result};
use flight::Tally;
use scene::Scene;
use solve::Stepped;

fn check_domain_height(height: f64) -> Result<()> {
    let max = crate::model::MAX_HEIGHT as f64;
    if height.is_finite() && (0.0..=max).contains(&height) {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "reserved height must be within 0..={max} m, got {height}"
        )))
    }
}

/// A wind tunnel around one car.
pub struct Tunnel {
    def: TunnelDef,
    nx: usize,
    ny: usize,
    voxel_size: f32,
    heights: Vec<f32>,
    scene: Scene,
    pool: Option<rayon::ThreadPool>,
    metrics: Metrics,
    heat: Vec<AtomicU32>,
    heatmap: Vec<f32>,
    stepped: Stepped,
    positions: Vec<[f32; 3]>,
    last_particle_steps: u64,
    /// Set (from any thread) to stop the running evaluation; see [`Self::cancel_flag`].
    cancel: Arc<AtomicBool>,
    lattice: Option<lattice_tunnel::LatticeTunnel>,
    flow_plane: Option<FlowPlane>,
    drag_breakdown: Option<DragBreakdown>,
    last_cell_updates: u64,
    /// Lattice steps the last lattice run's averages cover.
    last_window_steps: u64,
}

impl Tunnel {
    /// A tunnel around `model` configured by `def` (validated here), its domain sized for the
    /// car itself.
    pub fn new(model: &VoxelModel, def: &TunnelDef) -> Result<Self> {
        Tunnel::with_domain_height(model, def, 0.0)
    }

    /// Like [`Self::new`] with the domain sized for cars up to `domain_height` m tall (as
    /// [`Self::reserve_height`] would, without building the scene twice).
    pub fn with_domain_height(
        model: &VoxelModel,
        def: &TunnelDef,
        domain_height: f64,
    ) -> Result<Self> {
        def.validate()?;
        def.validate_for_voxel_size(model.voxel_size())?;
        check_domain_height(domain_height)?;
        let pool = match def.threads {
            0 => None,
            n => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n as usize)
                    .build()
                    .map_err(|e| Error::invalid(format!("cannot start {n} threads: {e}")))?,
            ),
        };
        let heights = model.heights().to_vec();
        let scene = Scene::new(
            def,
            model.nx(),
            model.ny(),
            model.voxel_size(),
            &heights,
            domain_height,
        );
        let columns = model.nx() * model.ny();
        let mut tunnel = Tunnel {
            def: def.clone(),
            nx: model.nx(),
            ny: model.ny(),
            voxel_size: model.voxel_size(),
            heights,
            scene,
            pool,
            metrics: Metrics::default(),
            heat: (0..columns).map(|_| AtomicU32::new(0)).collect(),
            heatmap: vec![0.0; columns],
            stepped: Stepped::default(),
            positions: Vec::new(),
            last_particle_steps: 0,
            lattice: None,
            flow_plane: None,
            drag_breakdown: None,
            last_cell_updates: 0,
            last_window_steps: 0,
            cancel: Arc::new(AtomicBool::new(false)),
        };
        tunnel.reset();
        Ok(tunnel)
    }

    /// The tunnel's cancel flag. Setting it (from any thread) stops the `run` or `step` in
    /// progress, or the next one when none is running, with [`Error::Cancelled`]: within
    /// about a thousand particle flights (free solver), one time step (collisional) or at the
    /// end of the lattice step in progress (lattice; the flow so far is kept). The call it
    /// stops clears it. A cancelled evaluation leaves the metrics and heat map reset.
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancel.clone()
    }

    /// `Err(Cancelled)` once the cancel flag is set (and clears it). Solvers call this between
    /// units of work.
    fn check_cancelled(&mut self) -> Result<()> {
        if self.cancel.swap(false, Ordering::SeqCst) {
            self.reset();
            return Err(Error::Cancelled(
                "the tunnel evaluation was cancelled".to_string(),
            ));
        }
        Ok(())
    }

    /// The configuration.
    pub fn def(&self) -> &TunnelDef {
        &self.def
    }
    /// Columns along x.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Columns along y.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Column width, m.
    pub fn voxel_size(&self) -> f32 {
        self.voxel_size
    }
    /// Current column heights, m, `[ny][nx]`.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }

    /// Car height the domain is sized for, m: the tallest of the built car, every later design
    /// and [`Self::reserve_height`]. The inlet spans it plus the top margin.
    pub fn domain_height(&self) -> f64 {
        self.scene.domain_height
    }

    /// Sizes the domain for cars up to `height` m tall (it never shrinks), so that every design
    /// up to that height is measured with the same inlet and parcel mass — the kinetic energy
    /// and collision count of designs of different heights are then comparable. Resets the
    /// stepped simulation.
    ///
    /// With the lattice solver a taller domain is a taller lattice, built cold by the next
    /// run; one over the lattice's cell limit is refused here, naming the height, and the
    /// tunnel is unchanged.
    pub fn reserve_height(&mut self, height: f64) -> Result<()> {
        check_domain_height(height)?;
        let scene = self.scene_for(&self.heights, height.max(self.scene.domain_height))?;
        self.install_scene(scene);
        Ok(())
    }

    /// The scene of a car with column `heights` in a domain sized for at least
    /// `domain_height` m, checked to fit the lattice when the lattice solver runs.
    fn scene_for(&self, heights: &[f32], domain_height: f64) -> Result<Scene> {
        let scene = Scene::new(
            &self.def,
            self.nx,
            self.ny,
            self.voxel_size,
            heights,
            domain_height,
        );
        if self.def.solver == Solver::Lattice && scene.domain_height > self.scene.domain_height {
            let g = lattice_tunnel::Geometry::new(
                &self.def,
                self.nx,
                self.ny,
                self.voxel_size,
                scene.domain_height,
            );
            if let Err(e) = g {
                return Err(Error::invalid(format!(
                    "a lattice domain for cars {} m tall does not fit: {e}",
                    scene.domain_height
                )));
            }
        }
        Ok(scene)
    }

    /// Replaces the scene and resets the stepped simulation. A domain of another height is
    /// another lattice: the next lattice run builds it and starts cold.
    fn install_scene(&mut self, scene: Scene) {
        if scene.domain_height != self.scene.domain_height {
            self.lattice = None;
        }
        self.scene = scene;
        self.reset();
    }

    /// Replace the column heights (m, `[ny][nx]`); resets the stepped simulation. The domain
    /// keeps its size while the car fits under it (so successive designs share the inlet and
    /// parcel mass) and grows for a taller car.
    ///
    /// With the lattice solver a car that fits keeps the flow (the next run starts warm); a
    /// taller one gets a taller lattice, built cold by the next run, so no column is ever
    /// cut to the domain. A domain over the lattice's cell limit is refused, naming the
    /// height, and the tunnel is unchanged.
    pub fn set_heights(&mut self, heights: &[f32]) -> Result<()> {
        crate::model::check_heights(heights, self.nx, self.ny)?;
        let scene = self.scene_for(heights, self.scene.domain_height)?;
        self.heights.copy_from_slice(heights);
        self.install_scene(scene);
        // The lattice keeps its flow and re-flags only the cells that changed (warm start).
        if let Some(lt) = &mut self.lattice {
            lt.set_heights(&self.heights, self.voxel_size)?;
        }
        Ok(())
    }

    /// Time step of the stepped simulation, s: `time_step`, or half a voxel per step at the
    /// air speed when it is 0.
    pub fn time_step(&self) -> f64 {
        if self.def.time_step > 0.0 {
            self.def.time_step as f64
        } else {
            0.5 * self.voxel_size as f64 / self.def.air_speed()
        }
    }

    /// Radius used for particle–particle contacts by the collisional solver, m: the particle
    /// radius, or a quarter voxel for point particles (points never meet).
    pub fn contact_radius(&self) -> f64 {
        match self.def.solver {
            Solver::Free => 0.0,
            Solver::Collisional if self.def.particle_radius > 0.0 => {
                self.def.particle_radius as f64
            }
            Solver::Collisional => 0.25 * self.voxel_size as f64,
            Solver::Lattice => 0.0,
        }
    }

    /// One full evaluation (`bursts` bursts) by the fastest path; returns its metrics.
    ///
    /// The free solver flies every particle to its end in parallel (constant memory); the
    /// collisional solver steps the simulation until every burst has left the tunnel.
    pub fn run(&mut self) -> Result<&Metrics> {
        self.run_with_progress(&mut |_| true)
    }

    /// [`Self::run`] that reports the lattice solver's progress every few dozen steps;
    /// `progress` returning false stops the run with [`Error::Cancelled`]. The particle solvers
    /// never call it.
    pub fn run_with_progress(
        &mut self,
        progress: &mut (dyn FnMut(&LatticeProgress) -> bool + Send),
    ) -> Result<&Metrics> {
        if self.def.solver == Solver::Lattice {
            return self.run_lattice(self.def.lattice_max_steps as u64, true, progress);
        }
        self.reset();
        self.last_particle_steps = 0;
        let bursts = self.def.bursts as usize;
        let particles = self.def.particles as usize;
        self.check_cancelled()?;
        let tallies = match self.def.solver {
            Solver::Free => {
                let (scene, heat, seed) = (&self.scene, &self.heat, self.def.seed);
                let cancel = &*self.cancel;
                let work = || {
                    let mut tallies = Vec::with_capacity(bursts);
                    for b in 0..bursts as u64 {
                        if cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        tallies.push(solve::free_burst(scene, seed, b, particles, heat, cancel));
                    }
                    tallies
                };
                let tallies = match &self.pool {
                    Some(pool) => pool.install(work),
                    None => work(),
                };
                self.check_cancelled()?;
                tallies
            }
            Solver::Lattice => unreachable!("handled above"),
            Solver::Collisional => {
                let max_steps = self.max_steps();
                let mut steps = 0u64;
                while !self.stepped.done(bursts) {
                    if steps >= max_steps {
                        return Err(Error::Numerical(format!(
                            "collisional run did not finish within {max_steps} steps"
                        )));
                    }
                    self.check_cancelled()?;
                    self.advance()?;
                    steps += 1;
                }
                std::mem::take(&mut self.stepped.finished)
            }
        };
        let time = match self.def.solver {
            Solver::Free => bursts as f64 * self.scene.burst_time,
            Solver::Collisional | Solver::Lattice => self.stepped.time,
        };
        let metrics = self.assemble(&tallies, time);
        if let Err(e) = metrics.check_finite() {
            self.reset();
            return Err(e);
        }
        self.metrics = metrics;
        self.last_particle_steps = self.stepped.particle_steps;
        self.stepped = Stepped::default();
        self.sync_heatmap();
        Ok(&self.metrics)
    }

    /// Advance the time-stepped simulation by `steps · dt`. Bursts are released one after the
    /// other; once all have left, further steps change nothing. Metrics and the heat map
    /// cover what has happened so far.
    ///
    /// With the lattice solver, advances the flow by exactly `steps` lattice steps from where
    /// it is (0 does nothing), and the metrics cover those steps.
    pub fn step(&mut self, steps: u32) -> Result<()> {
        if self.def.solver == Solver::Lattice {
            if steps > 0 {
                self.run_lattice(steps as u64, false, &mut |_| true)?;
            }
            return Ok(());
        }
        let bursts = self.def.bursts as usize;
        for _ in 0..steps {
            if self.stepped.done(bursts) {
                break;
            }
            self.check_cancelled()?;
            self.advance()?;
        }
        let mut tallies = self.stepped.finished.clone();
        if self.stepped.current.emitted > 0 {
            tallies.push(self.stepped.current);
        }
        self.metrics = self.assemble(&tallies, self.stepped.time);
        self.metrics.check_finite()?;
        self.positions.clear();
        self.positions.extend(
            self.stepped
                .particles
                .iter()
                .map(|p| [p.pos.x as f32, p.pos.y as f32, p.pos.z as f32]),
        );
        self.sync_heatmap();
        Ok(())
    }

    fn advance(&mut self) -> Result<()> {
        let dt = self.time_step();
        let contact = self.contact_radius();
        let (bursts, particles, seed) = (
            self.def.bursts as usize,
            self.def.particles as usize,
            self.def.seed,
        );
        let (stepped, scene, heat) = (&mut self.stepped, &self.scene, &self.heat);
        let mut work = || stepped.step(scene, seed, bursts, particles, dt, contact, heat);
        match &self.pool {
            Some(pool) => pool.install(work),
            None => work(),
        }
    }

    fn max_steps(&self) -> u64 {
        let per_burst = (self.scene.stepped_time_limit / self.time_step()).ceil() as u64 + 1;
        per_burst * self.def.bursts as u64
    }

    /// Particle-steps (live particles summed over steps) of the stepped simulation so far, or
    /// of the last collisional `run`; 0 for a free `run`. The unit of work of stepping.
    pub fn particle_steps(&self) -> u64 {
        self.stepped.particle_steps.max(self.last_particle_steps)
    }

    /// Clear the stepped simulation, the metrics and the heat map.
    pub fn reset(&mut self) {
        self.stepped = Stepped::default();
        self.positions.clear();
        self.heat.iter().for_each(|c| c.store(0, Ordering::Relaxed));
        self.heatmap.iter_mut().for_each(|c| *c = 0.0);
        self.metrics = self.assemble(&[], 0.0);
    }

    /// Metrics of the last `run`, or of the stepped simulation so far.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// Positions (m) of the live particles of the stepped simulation after the last `step`.
    pub fn particles(&self) -> &[[f32; 3]] {
        &self.positions
    }

    /// Collisions per column, `[ny][nx]`, of the last run or the stepped simulation so far.
    pub fn heatmap(&self) -> &[f32] {
        &self.heatmap
    }

    /// Time-averaged near-wall air speed over the air speed per column, `[ny][nx]`, of the
    /// last lattice run: the speed in the fluid cell just above each column's top surface,
    /// sampled with the surface pressure of [`Self::heatmap`] over the same windows. An error
    /// for the particle solvers (they have no flow field) and before a lattice run.
    pub fn near_wall_speed(&self) -> Result<&[f32]> {
        if self.def.solver != Solver::Lattice {
            return Err(Error::invalid(format!(
                "the {} tunnel has no near-wall speed map; only the lattice solver measures the flow",
                self.def.solver.name()
            )));
        }
        self.lattice
            .as_ref()
            .and_then(|l| l.near_wall_speed())
            .ok_or_else(|| {
                Error::invalid("no near-wall speed map: the lattice has not run this design")
            })
    }

    fn sync_heatmap(&mut self) {
        for (out, c) in self.heatmap.iter_mut().zip(&self.heat) {
            *out = c.load(Ordering::Relaxed) as f32;
        }
    }

    /// Metrics from per-burst sums: forces as momentum per burst time, energies per burst.
    fn assemble(&self, bursts: &[Tally], simulated_time: f64) -> Metrics {
        let s = &self.scene;
        let m = s.particle_mass;
        let per_burst = |t: &Tally| {
            (
                m * t.impulse.x / s.burst_time,
                m * t.impulse.y / s.burst_time,
                m * t.impulse.z / s.burst_time,
            )
        };
        let b = bursts.len().max(1) as f64;
        let mut total = Tally::default();
        bursts.iter().for_each(|t| total.add(t));
        let drags: Vec<f64> = bursts.iter().map(|t| per_burst(t).0).collect();
        let drag = drags.iter().sum::<f64>() / b;
        let stderr = if drags.len() >= 2 {
            let var =
                drags.iter().map(|d| (d - drag).powi(2)).sum::<f64>() / (drags.len() - 1) as f64;
            (var / drags.len() as f64).sqrt()
        } else {
            f64::NAN
        };
        let frontal_area = s.body.frontal_area();
        let u = self.def.air_speed();
        let q = 0.5 * self.def.air_density as f64 * u * u;
        Metrics {
            drag_force: drag,
            lift_force: bursts.iter().map(|t| per_burst(t).2).sum::<f64>() / b,
            side_force: bursts.iter().map(|t| per_burst(t).1).sum::<f64>() / b,
            drag_force_stderr: stderr,
            drag_coefficient: if frontal_area > 0.0 {
                drag / (q * frontal_area)
            } else {
                0.0
            },
            frontal_area,
            kinetic_energy: m * total.ke_out / b,
            kinetic_energy_ratio: if total.ke_in > 0.0 {
                total.ke_out / total.ke_in
            } else {
                0.0
            },
            collision_count: total.collisions as f64 / (b * self.def.base_cycle_count as f64),
            collisions: total.collisions,
            particles_emitted: total.emitted,
            particles_hit: total.hit,
            particles_exited: total.exited,
            particles_absorbed: total.absorbed,
            heightmap_sum: crate::model::heightmap_sum(&self.heights, self.voxel_size),
            simulated_time,
            reynolds_number: 0.0,
            lattice_steps: 0,
            // Particle runs always finish; a lattice has converged only after a run says so.
            converged: self.def.solver != Solver::Lattice,
            blockage_ratio: frontal_area / ((s.max.y - s.min.y) * (s.max.z - s.min.z)),
        }
    }
}

/// Evaluate `model` once with `def`: a convenience for `Tunnel::new(..)?.run()`.
pub fn evaluate(model: &VoxelModel, def: &TunnelDef) -> Result<Metrics> {
    Ok(*Tunnel::new(model, def)?.run()?)
}
