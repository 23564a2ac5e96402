//! The lattice-Boltzmann tunnel: the car's columns as a solid mask on a [`flow::Lattice`],
//! run until the drag settles, with results in physical units.
//!
//! **Units.** A cell is `voxel_size / cells_per_voxel` long. The inflow runs at the lattice
//! speed `U_lat` cells/step (Mach `√3 U_lat`), so a step lasts `dt = U_lat dx / U`. Forces
//! scale as `F = F_lat ρ dx² (U / U_lat)²`. The lattice viscosity is set by the Reynolds
//! number the lattice runs at, based on the car's length: `ν_lat = U_lat L_cells / Re`. A car
//! at road speed has Re ≈ 10⁷; a 64-cell car cannot resolve that, so by default the lattice
//! runs at the car's real Re with the Smagorinsky model carrying the dissipation of the eddies
//! the grid does not resolve (an under-resolved LES), and the car's surface takes Spalding's
//! law of the wall ([`WallModel::Spalding`], the default): the first cell lies far outside
//! the viscous sublayer. `Metrics::reynolds_number` reports the Re used.
//!
//! **Tunnel.** Velocity inlet upstream, pressure outlet downstream, and a floor that moves at
//! the air speed (a rolling road), so no boundary layer grows on it ahead of the car. The
//! sides and the top are open by default ([`FarField::Open`]): the free stream's pressure,
//! air leaving with a zero-gradient velocity and entering with the free stream's velocity
//! along the face, so the air the car displaces is not squeezed past it as between the walls
//! of a closed test section ([`FarField::Slip`]); the F1's drag then moves by under 1 % when
//! every margin doubles, against 10 % with slip walls. Yaw turns the inflow in the x–y plane;
//! the sides then hold the yawed far-field velocity, so the cross-wind enters on one side and
//! leaves on the other, the top is a slip face, and the road keeps moving along the car's
//! axis at the inflow's x speed. The margins are those of the [`TunnelDef`], each widened to
//! at least [`MIN_MARGINS`] times the car's size, which keeps outlet reflections small.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::flow::{self, Domain, Face, Lattice, Monitor, Relaxation, StepTally, WallKind};
use crate::model::round_to_voxels;
use crate::{Error, Result};

use super::surface_probes::{find_probes, find_tops, FaceForces, Probe};
use super::{FarField, TunnelDef, WallModel};

/// Dynamic viscosity of air at 15 °C, Pa·s.
pub const AIR_VISCOSITY: f64 = 1.81e-5;

/// Smallest margins of the lattice tunnel as multiples of the car's size: upstream and
/// downstream of its length, each side of its width, above its height.
pub const MIN_MARGINS: [f64; 4] = [0.5, 1.0, 0.75, 1.5];

/// Steps between samples of the surface pressure, fluxes and the flow picture.
const SAMPLE_EVERY: u64 = 8;
/// Complete windows the reported averages cover (the convergence test looks at as many).
const AVERAGED: usize = 4;
/// Convergence windows per car passage for a warm start (one for a cold start).
const WARM_WINDOWS_PER_PASSAGE: f64 = 5.0;
/// Steps between checks that the flow is still physical.
const HEALTH_EVERY: u64 = 256;

/// Where the car sits in the lattice, and the unit conversions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Geometry {
    /// Lattice cells along x, y, z.
    pub n: [usize; 3],
    /// Cells per voxel edge.
    pub per_voxel: usize,
    /// First cell of the car along x and y.
    pub offset: [usize; 2],
    /// Columns of the car.
    pub columns: [usize; 2],
    /// Cell edge, m.
    pub dx: f64,
    /// Inflow speed, cells/step, and its direction in the x–y plane.
    pub u_lat: f64,
    pub inflow: [f32; 3],
    /// Lattice kinematic viscosity, cells²/step.
    pub nu: f64,
    /// Reynolds number on the car's length that the lattice runs at.
    pub reynolds: f64,
    /// What bounds the air at the sides and the top.
    pub far_field: FarField,
    /// How the car's surface holds the air.
    pub wall_model: WallModel,
}

impl Geometry {
    /// Steps the air takes to pass the car (at least 64): the automatic window of a cold
    /// start's running mean.
    pub fn passage_window(&self) -> usize {
        let length_cells = (self.columns[0] * self.per_voxel) as f64;
        (length_cells / self.u_lat).round().max(64.0) as usize
    }

    /// The lattice for a car of `nx × ny` columns of `voxel_size` m, in a domain sized for
    /// cars up to `domain_height` m.
    pub fn new(
        def: &TunnelDef,
        nx: usize,
        ny: usize,
        voxel_size: f32,
        domain_height: f64,
    ) -> Result<Self> {
        let per_voxel = def.lattice_cells_per_voxel as usize;
        let dx = voxel_size as f64 / per_voxel as f64;
        let cells = |m: f64| (m / dx - 1e-9).ceil().max(0.0) as usize;
        let (length, width) = (nx as f64 * voxel_size as f64, ny as f64 * voxel_size as f64);
        let height = domain_height.max(voxel_size as f64);
        let up = cells((def.margin_upstream as f64).max(MIN_MARGINS[0] * length)).max(2);
        let down = cells((def.margin_downstream as f64).max(MIN_MARGINS[1] * length)).max(2);
        let side = cells((def.margin_side as f64).max(MIN_MARGINS[2] * width)).max(2);
        let top = cells((def.margin_top as f64).max(MIN_MARGINS[3] * height)).max(2);
        let n = [
            up + nx * per_voxel + down,
            2 * side + ny * per_voxel,
            cells(height) + top,
        ];
        let total = n[0] as u128 * n[1] as u128 * n[2] as u128;
        if total > flow::MAX_CELLS as u128 {
            return Err(Error::invalid(format!(
                "the lattice tunnel would need {} x {} x {} cells, over the limit of {}: lower lattice_cells_per_voxel or the margins",
                n[0], n[1], n[2], flow::MAX_CELLS
            )));
        }
        let u_lat = def.lattice_speed as f64;
        let yaw = (def.yaw_deg as f64).to_radians();
        let length_cells = (nx * per_voxel) as f64;
        let reynolds = if def.lattice_reynolds > 0.0 {
            def.lattice_reynolds as f64
        } else {
            def.air_speed() * length / (AIR_VISCOSITY / def.air_density as f64)
        };
        let nu = u_lat * length_cells / reynolds;
        // τ = 3ν + ½ in f32: a viscosity below its resolution leaves no viscosity at all.
        let tau = Relaxation::for_viscosity(nu as f32, def.lattice_smagorinsky).tau;
        if !(tau.is_finite() && tau > 0.5) {
            let re = if def.lattice_reynolds > 0.0 {
                format!("{reynolds:e}")
            } else {
                format!("0 (the car's own, {reynolds:.3e})")
            };
            return Err(Error::invalid(format!(
                "lattice_reynolds and lattice_speed ({re} and {} cells/step) give a \
                 lattice viscosity of {nu:.2e} cells²/step over the car's {length_cells} cells, too \
                 small to resolve (relaxation time {tau}, must be above 1/2): lower \
                 lattice_reynolds, or raise lattice_speed or lattice_cells_per_voxel",
                def.lattice_speed
            )).with_fields(&["lattice_reynolds", "lattice_speed"]));
        }
        Ok(Geometry {
            n,
            per_voxel,
            offset: [up, side],
            columns: [nx, ny],
            dx,
            u_lat,
            inflow: [(u_lat * yaw.cos()) as f32, (u_lat * yaw.sin()) as f32, 0.0],
            nu,
            reynolds,
            far_field: def.lattice_far_field,
            wall_model: def.lattice_wall_model,
        })
    }

    /// Solid mask `[z][y][x]` of the car with `heights` (m, `[ny][nx]`, rounded to voxels);
    /// a column taller than the lattice is an error, never cut to it.
    pub fn mask(&self, heights: &[f32], voxel_size: f32) -> Result<Vec<bool>> {
        let [nx, ny, nz] = self.n;
        let k = self.per_voxel;
        let mut solid = vec![false; nx * ny * nz];
        for j in 0..self.columns[1] {
            for i in 0..self.columns[0] {
                let h = round_to_voxels(heights[j * self.columns[0] + i], voxel_size);
                let top = (h / voxel_size).round() as usize * k;
                if top > nz {
                    return Err(Error::invalid(format!(
                        "a column {h} m tall does not fit the lattice, {} m tall",
                        nz as f64 * self.dx
                    )));
                }
                for z in 0..top {
                    for y in self.offset[1] + j * k..self.offset[1] + (j + 1) * k {
                        let row = nx * (y + ny * z);
                        for x in self.offset[0] + i * k..self.offset[0] + (i + 1) * k {
                            solid[row + x] = true;
                        }
                    }
                }
            }
        }
        Ok(solid)
    }

    /// The car's column at cell `(x, y)`, if any.
    pub(super) fn column(&self, x: usize, y: usize) -> Option<usize> {
        let (i, j) = (
            x.checked_sub(self.offset[0])?,
            y.checked_sub(self.offset[1])?,
        );
        let (i, j) = (i / self.per_voxel, j / self.per_voxel);
        (i < self.columns[0] && j < self.columns[1]).then_some(j * self.columns[0] + i)
    }

    pub(super) fn domain(&self, solid: Vec<bool>) -> Domain {
        let mut d = Domain::periodic(self.n);
        d.solid = solid;
        // Under yaw the cross-wind must cross the tunnel: free-slip sides would turn it back
        // along x. The sides then hold the far-field velocity (air enters on the windward
        // side and leaves on the leeward one), as the inlet does, and the top stays a slip
        // face: an open top lets part of the cross-wind out (3.7 % of it in the empty tunnel).
        let yawed = self.inflow[1] != 0.0;
        // An open face is the outlet's rule on a face along the stream: the free stream's
        // pressure, the velocity zero-gradient, so the air the car displaces can leave.
        let (sides, top) = match self.far_field {
            _ if yawed => (Face::Wall(self.inflow), Face::Slip),
            FarField::Open => (Face::Outlet, Face::Outlet),
            FarField::Slip => (Face::Slip, Face::Slip),
        };
        d.faces = [
            Face::Inlet,
            Face::Outlet,
            sides,
            sides,
            Face::Wall([self.inflow[0], 0.0, 0.0]),
            top,
        ];
        d.set_uniform_inflow(self.inflow);
        d
    }
}

/// What to change when the flow leaves the physical range, for the settings `def` and the
/// Reynolds number `reynolds` the lattice ran at.
fn divergence_hint(def: &TunnelDef, reynolds: f64) -> String {
    let re = if def.lattice_reynolds > 0.0 {
        format!("lower lattice_reynolds (now {reynolds})")
    } else {
        format!(
            "set lattice_reynolds below the car's own {reynolds:.3e} (0, the default, runs at it)"
        )
    };
    format!("lower lattice_speed, raise lattice_smagorinsky or {re}")
}

/// How far a run has come, for progress bars.
#[derive(Debug, Clone, Copy)]
pub struct LatticeProgress {
    /// Steps taken in this run.
    pub steps: u64,
    /// Step cap of this run.
    pub max_steps: u64,
    /// Relative change of the drag's running mean between the last two windows (NaN before
    /// there are two).
    pub change: f64,
    /// Mean drag over the last window, N.
    pub drag: f64,
}

/// Averages of one run, lattice units unless said otherwise.
#[derive(Debug, Clone, Default)]
pub(crate) struct LatticeResult {
    /// Mean force on the car over the last (up to four) windows: the momentum exchange.
    pub force: [f64; 3],
    /// `force[0]` by the kind of fluid cell that gave it (`WallKind as usize`).
    pub drag_by_kind: [f64; WallKind::COUNT],
    /// Time-mean forces on the car's faces over the same windows (sampled).
    pub faces: FaceForces,
    pub drag_stderr: f64,
    /// Mass bounced back by the car per step.
    pub bounced: f64,
    /// Kinetic-energy flux Σ ½ ρ |u|² u_x through the first and the last layer.
    pub ke_flux_in: f64,
    pub ke_flux_out: f64,
    /// Time-averaged pressure coefficient per column `[ny][nx]`.
    pub cp: Vec<f32>,
    /// Time-averaged speed in the fluid cells just above each column's top surface (the
    /// floor for a column of height 0), per column `[ny][nx]`, cells/step.
    pub near_wall_speed: Vec<f32>,
    /// Time-averaged speed on the centre plane `[z][x]`, cells/step, and solid flags.
    pub plane_speed: Vec<f32>,
    pub plane_solid: Vec<bool>,
    pub steps: u64,
    /// Steps the averages cover.
    pub window_steps: u64,
    pub converged: bool,
}

/// Sums over one convergence window.
#[derive(Debug, Clone, Default)]
struct Window {
    samples: u64,
    ke_in: f64,
    ke_out: f64,
    /// Σ of the face forces over the samples.
    faces: FaceForces,
    probe_rho: Vec<f64>,
    near_wall: Vec<f64>,
    plane: Vec<f64>,
    tallies: Vec<StepTally>,
}

/// The lattice of one car, kept between runs so a changed design starts from the last flow.
#[derive(Clone)]
pub(crate) struct LatticeTunnel {
    pub geometry: Geometry,
    lattice: Lattice,
    /// Fluid cells next to a car cell (x, y, z), that cell's column, and which face of it
    /// the fluid cell is before.
    probes: Vec<Probe>,
    /// The fluid cell on top of each lattice column under the car (x, y, z) and the car's
    /// column it belongs to: where the near-wall speed is sampled.
    tops: Vec<([usize; 3], usize)>,
    plane_y: usize,
    /// Near-wall speed over the inflow speed per column `[ny][nx]` of the last completed
    /// run, while the car is still the one it ran with.
    near_wall_speed: Option<Vec<f32>>,
}

impl LatticeTunnel {
    pub fn new(
        def: &TunnelDef,
        geometry: Geometry,
        heights: &[f32],
        voxel_size: f32,
    ) -> Result<Self> {
        let solid = geometry.mask(heights, voxel_size)?;
        let relax = Relaxation::for_viscosity(geometry.nu as f32, def.lattice_smagorinsky)
            .with(def.lattice_collision);
        let domain = geometry.domain(solid);
        let mut lattice = Lattice::new(def.lattice_velocity_set, &domain, relax, geometry.inflow)?;
        if geometry.wall_model == WallModel::Spalding {
            lattice.set_wall_function(Some(flow::WallFunction { nu: geometry.nu }));
        }
        let plane_y = geometry.n[1] / 2;
        let mut t = LatticeTunnel {
            geometry,
            lattice,
            probes: Vec::new(),
            tops: Vec::new(),
            plane_y,
            near_wall_speed: None,
        };
        t.probes = find_probes(&t.geometry, &domain.solid);
        t.tops = find_tops(&t.geometry, &domain.solid);
        Ok(t)
    }

    /// Time-averaged air speed over the inflow speed in the fluid cells just above each
    /// column's top surface (the floor where a column has height 0), `[ny][nx]`, averaged
    /// over a column's lattice cells, sampled with the surface pressure and over the same
    /// windows. `None` before a run completes and after the heights change.
    pub fn near_wall_speed(&self) -> Option<&[f32]> {
        self.near_wall_speed.as_deref()
    }

    /// Replaces the car's heights, keeping the flow; returns the cells that changed.
    pub fn set_heights(&mut self, heights: &[f32], voxel_size: f32) -> Result<usize> {
        let solid = self.geometry.mask(heights, voxel_size)?;
        let changed = self.lattice.set_solid(&solid)?;
        if changed > 0 {
            self.probes = find_probes(&self.geometry, &solid);
            self.tops = find_tops(&self.geometry, &solid);
            self.near_wall_speed = None;
        }
        Ok(changed)
    }

    /// The velocity set of the lattice.
    pub fn velocities(&self) -> flow::Velocities {
        self.lattice.velocities()
    }

    /// Lattice cells.
    pub fn cells(&self) -> u64 {
        let n = self.geometry.n;
        (n[0] * n[1] * n[2]) as u64
    }

    /// Memory per cell, bytes.
    pub fn bytes_per_cell(&self) -> f64 {
        self.lattice.bytes_per_cell()
    }

    /// Runs until the drag's running mean settles (or `max_steps`), from the current flow.
    /// `cancel` is looked at before every step: once it is set, the run stops with
    /// [`Error::Cancelled`] at the end of the step in progress.
    pub fn run(
        &mut self,
        def: &TunnelDef,
        max_steps: u64,
        cold_settle: bool,
        cancel: &AtomicBool,
        progress: &mut (dyn FnMut(&LatticeProgress) -> bool + Send),
    ) -> Result<LatticeResult> {
        self.near_wall_speed = None;
        let g = &self.geometry;
        // A cold start first lets the starting impulse leave the domain.
        let cold = cold_settle && self.lattice.steps() == 0;
        let settle = if cold {
            // Even, so that windows end on the whole step pairs the loop checks at.
            (((g.n[0] as f64 / g.u_lat) as u64).min(max_steps / 2) + 1) & !1
        } else {
            0
        };
        // The automatic window is the time the air takes to pass the car; a warm start
        // begins near the answer and judges it on windows of a fifth of that, with the
        // tolerance a fifth too: the same drift per passage.
        let passage = g.passage_window();
        let (window, tolerance) = match def.lattice_window {
            0 if cold => (passage, def.lattice_tolerance as f64),
            0 => (
                ((passage as f64 / WARM_WINDOWS_PER_PASSAGE).round() as usize).max(64),
                def.lattice_tolerance as f64 / WARM_WINDOWS_PER_PASSAGE,
            ),
            w => (w as usize, def.lattice_tolerance as f64),
        };
        let window = window + window % 2;
        // A transient can pause by chance, so the mean must hold still for two windows in a
        // row, unless a warm start's windows are whole passages.
        let confirmations = if cold || window < passage { 2 } else { 1 };
        let mut mon = Monitor::new(window, tolerance);
        // The last AVERAGED complete windows; the result averages over them.
        let (mut current, mut recent) = (self.empty_window(), Vec::<Window>::new());
        let mut steps = 0u64;
        let mut converged = false;
        let hint = divergence_hint(def, g.reynolds);
        let hint = hint.as_str();
        while steps < max_steps {
            // One relaxed load per step, against steps of microseconds or more.
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Cancelled(format!(
                    "the lattice run was cancelled after {steps} steps"
                )));
            }
            let t = self.lattice.step();
            steps += 1;
            if steps > settle {
                mon.push(t.force[0]);
                current.tallies.push(t);
            }
            if steps % 2 == 1 {
                if steps > settle && steps % SAMPLE_EVERY == 1 {
                    self.sample(&mut current);
                }
                if steps % HEALTH_EVERY == 1 {
                    flow::check_health(&self.lattice, hint)?;
                }
                continue;
            }
            // Windows, progress and convergence on whole step pairs.
            if current.tallies.len() >= window {
                recent.push(std::mem::replace(&mut current, self.empty_window()));
                if recent.len() > AVERAGED {
                    recent.remove(0);
                }
            }
            if !mon.is_empty() && !mon.mean().is_finite() {
                return Err(Error::Numerical(format!(
                    "the lattice force became NaN after {steps} steps: {hint}"
                )));
            }
            if steps.is_multiple_of(64) {
                let drag = mon.mean();
                let p = LatticeProgress {
                    steps,
                    max_steps,
                    change: mon.change().unwrap_or(f64::NAN),
                    drag,
                };
                if !progress(&p) {
                    return Err(Error::Cancelled(format!(
                        "lattice run stopped after {steps} steps"
                    )));
                }
            }
            if mon.settled(confirmations) {
                converged = true;
                break;
            }
        }
        flow::check_health(&self.lattice, hint)?;
        if recent.is_empty() || current.tallies.len() >= window / 2 {
            recent.push(current);
        }
        let w = self.merge(recent);
        let r = self.result(&w, &mon, steps, converged);
        let u_lat = self.geometry.u_lat;
        self.near_wall_speed = Some(
            r.near_wall_speed
                .iter()
                .map(|&s| (s as f64 / u_lat) as f32)
                .collect(),
        );
        Ok(r)
    }

    /// One window's worth of sums covering all of `windows`.
    fn merge(&self, windows: Vec<Window>) -> Window {
        let mut all = self.empty_window();
        for w in windows {
            all.samples += w.samples;
            all.ke_in += w.ke_in;
            all.ke_out += w.ke_out;
            all.faces.add(&w.faces);
            for (a, b) in all.probe_rho.iter_mut().zip(&w.probe_rho) {
                *a += b;
            }
            for (a, b) in all.near_wall.iter_mut().zip(&w.near_wall) {
                *a += b;
            }
            for (a, b) in all.plane.iter_mut().zip(&w.plane) {
                *a += b;
            }
            all.tallies.extend(w.tallies);
        }
        all
    }

    fn empty_window(&self) -> Window {
        Window {
            probe_rho: vec![0.0; self.probes.len()],
            near_wall: vec![0.0; self.tops.len()],
            plane: vec![0.0; self.geometry.n[0] * self.geometry.n[2]],
            ..Window::default()
        }
    }

    fn sample(&self, w: &mut Window) {
        let [nx, ny, nz] = self.geometry.n;
        w.samples += 1;
        let wall = flow::WallFunction {
            nu: self.geometry.nu,
        };
        for (k, probe) in self.probes.iter().enumerate() {
            let p = probe.cell;
            if let Some((rho, u)) = self.lattice.moments(p[0], p[1], p[2]) {
                w.probe_rho[k] += rho as f64;
                w.faces
                    .add_face(probe, rho as f64, u.map(|v| v as f64), &wall);
            }
        }
        for (k, (p, _)) in self.tops.iter().enumerate() {
            if let Some((_, u)) = self.lattice.moments(p[0], p[1], p[2]) {
                w.near_wall[k] += ((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) as f64).sqrt();
            }
        }
        let flux = |x: usize| {
            let mut s = 0.0;
            for z in 0..nz {
                for y in 0..ny {
                    if let Some((rho, u)) = self.lattice.moments(x, y, z) {
                        let u2 = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) as f64;
                        s += 0.5 * rho as f64 * u2 * u[0] as f64;
                    }
                }
            }
            s
        };
        w.ke_in += flux(0);
        w.ke_out += flux(nx - 1);
        for z in 0..nz {
            for x in 0..nx {
                if let Some((_, u)) = self.lattice.moments(x, self.plane_y, z) {
                    w.plane[z * nx + x] +=
                        ((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) as f64).sqrt();
                }
            }
        }
    }

    fn result(&self, w: &Window, mon: &Monitor, steps: u64, converged: bool) -> LatticeResult {
        let g = &self.geometry;
        let [nx, _, nz] = g.n;
        let count = w.tallies.len().max(1) as f64;
        let mut force = [0.0; 3];
        let mut drag_by_kind = [0.0; WallKind::COUNT];
        let mut bounced = 0.0;
        for t in &w.tallies {
            for (sum, f) in force.iter_mut().zip(t.force) {
                *sum += f / count;
            }
            for (sum, f) in drag_by_kind.iter_mut().zip(t.drag_by_kind) {
                *sum += f / count;
            }
            bounced += t.bounced / count;
        }
        let samples = w.samples.max(1) as f64;
        let columns = g.columns[0] * g.columns[1];
        let (mut cp_sum, mut cp_n) = (vec![0.0f64; columns], vec![0u32; columns]);
        let q_lat = 0.5 * g.u_lat * g.u_lat;
        for (k, probe) in self.probes.iter().enumerate() {
            let p = (w.probe_rho[k] / samples - 1.0) * flow::CS2 as f64;
            cp_sum[probe.column] += p / q_lat;
            cp_n[probe.column] += 1;
        }
        let cp = cp_sum
            .iter()
            .zip(&cp_n)
            .map(|(s, &n)| if n > 0 { (s / n as f64) as f32 } else { 0.0 })
            .collect();
        let (mut wall_sum, mut wall_n) = (vec![0.0f64; columns], vec![0u32; columns]);
        for (k, (_, col)) in self.tops.iter().enumerate() {
            wall_sum[*col] += w.near_wall[k] / samples;
            wall_n[*col] += 1;
        }
        let near_wall_speed = wall_sum
            .iter()
            .zip(&wall_n)
            .map(|(s, &n)| if n > 0 { (s / n as f64) as f32 } else { 0.0 })
            .collect();
        let mut plane_solid = vec![false; nx * nz];
        for z in 0..nz {
            for x in 0..nx {
                plane_solid[z * nx + x] = self.lattice.moments(x, self.plane_y, z).is_none();
            }
        }
        LatticeResult {
            force,
            drag_by_kind,
            faces: w.faces.scaled(1.0 / samples),
            drag_stderr: mon.stderr(),
            bounced,
            ke_flux_in: w.ke_in / samples,
            ke_flux_out: w.ke_out / samples,
            cp,
            near_wall_speed,
            plane_speed: w.plane.iter().map(|s| (s / samples) as f32).collect(),
            plane_solid,
            steps,
            window_steps: w.tallies.len() as u64,
            converged,
        }
    }
}

#[cfg(test)]
#[path = "lattice_tunnel_tests.rs"]
mod tests;
