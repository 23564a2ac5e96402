//! How a [`Tunnel`] runs its lattice: the lattice tunnel built at the first run and kept,
//! a run's result in physical units, the centre-plane flow, and the flow state that tunnels
//! of the same lattice share.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use super::lattice_tunnel::{self, LatticeProgress};
use super::{DragBreakdown, Metrics, Solver, Tunnel};
use crate::{Error, Result};

/// A snapshot of a lattice tunnel's flow ([`Tunnel::flow_state`]); cheap to clone (shared).
#[derive(Clone)]
pub struct FlowState {
    lattice: Arc<lattice_tunnel::LatticeTunnel>,
}

impl FlowState {
    fn velocities(&self) -> crate::flow::Velocities {
        self.lattice.velocities()
    }
}

impl std::fmt::Debug for FlowState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlowState")
            .field("cells", &self.lattice.geometry.n)
            .finish()
    }
}

/// The time-averaged flow on the tunnel's centre plane (y = half width), side view.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowPlane {
    /// Cells along x and z.
    pub nx: usize,
    pub nz: usize,
    /// Cell edge, m.
    pub cell_size: f64,
    /// First cell of the car along x (the upstream edge of its first column); the cells
    /// before it are the upstream margin.
    pub car_start: usize,
    /// Mean speed over the air speed, `[z][x]` (z = 0 is the floor); 0 in solid cells.
    pub speed: Vec<f32>,
    /// Solid (car) cells, `[z][x]`.
    pub solid: Vec<bool>,
}

impl Tunnel {
    /// Steps the lattice's air takes to pass the car: the automatic `lattice_window` of a
    /// run from rest (a warm start's is a fifth of it).
    pub fn lattice_passage_window(&self) -> Result<u32> {
        Ok(self.lattice_geometry()?.passage_window() as u32)
    }

    /// Sets the lattice's convergence window (`lattice_window`, steps; 0 = automatic) for the
    /// runs that follow; the flow is kept.
    pub fn set_lattice_window(&mut self, steps: u32) {
        self.def.lattice_window = steps;
    }

    /// Where the car sits in a lattice for the current settings and domain.
    pub(super) fn lattice_geometry(&self) -> Result<lattice_tunnel::Geometry> {
        lattice_tunnel::Geometry::new(
            &self.def,
            self.nx,
            self.ny,
            self.voxel_size,
            self.scene.domain_height,
        )
    }

    /// Runs the lattice for at most `max_steps` from its current flow (built cold if there is
    /// none; `cold_settle` then lets the starting impulse pass before averaging).
    pub(super) fn run_lattice(
        &mut self,
        max_steps: u64,
        cold_settle: bool,
        progress: &mut (dyn FnMut(&LatticeProgress) -> bool + Send),
    ) -> Result<&Metrics> {
        if self.lattice.is_none() {
            let g = self.lattice_geometry()?;
            self.lattice = Some(lattice_tunnel::LatticeTunnel::new(
                &self.def,
                g,
                &self.heights,
                self.voxel_size,
            )?);
        }
        let (def, pool, cancel) = (&self.def, &self.pool, &*self.cancel);
        let lt = self.lattice.as_mut().expect("built above");
        let mut work = || lt.run(def, max_steps, cold_settle, cancel, progress);
        let r = match pool {
            Some(pool) => pool.install(work),
            None => work(),
        };
        let r = match r {
            Err(Error::Cancelled(e)) => {
                // The flag has done its work: the next call runs.
                self.cancel.store(false, Ordering::SeqCst);
                self.reset();
                return Err(Error::Cancelled(e));
            }
            r => r?,
        };
        let lt = self.lattice.as_ref().expect("built above");
        self.last_cell_updates = lt.cells() * r.steps;
        self.last_window_steps = r.window_steps;
        let metrics = self.assemble_lattice(lt, &r);
        metrics.check_finite()?;
        self.metrics = metrics;
        let newtons = self.force_scale(&lt.geometry);
        self.drag_breakdown = Some(DragBreakdown::new(
            r.drag_by_kind.map(|f| f * newtons),
            r.faces.scaled(newtons),
        ));
        self.heatmap.copy_from_slice(&r.cp);
        let g = &lt.geometry;
        self.flow_plane = Some(FlowPlane {
            nx: g.n[0],
            nz: g.n[2],
            cell_size: g.dx,
            car_start: g.offset[0],
            speed: r
                .plane_speed
                .iter()
                .map(|v| (*v as f64 / g.u_lat) as f32)
                .collect(),
            solid: r.plane_solid.clone(),
        });
        Ok(&self.metrics)
    }

    /// Metrics in physical units from a lattice run.
    fn assemble_lattice(
        &self,
        lt: &lattice_tunnel::LatticeTunnel,
        r: &lattice_tunnel::LatticeResult,
    ) -> Metrics {
        let g = &lt.geometry;
        let u = self.def.air_speed();
        let rho = self.def.air_density as f64;
        let speed_ratio = u / g.u_lat;
        let force = self.force_scale(g);
        let power = force * speed_ratio;
        let drag = r.force[0] * force;
        let frontal_area = self.scene.body.frontal_area();
        let q = 0.5 * rho * u * u;
        let flow_through = g.n[0] as f64 * g.dx / u;
        let dt = g.u_lat * g.dx / u;
        Metrics {
            drag_force: drag,
            lift_force: r.force[2] * force,
            side_force: r.force[1] * force,
            drag_force_stderr: r.drag_stderr * force,
            drag_coefficient: if frontal_area > 0.0 {
                drag / (q * frontal_area)
            } else {
                0.0
            },
            frontal_area,
            kinetic_energy: r.ke_flux_out * power * flow_through,
            kinetic_energy_ratio: if r.ke_flux_in > 0.0 {
                r.ke_flux_out / r.ke_flux_in
            } else {
                0.0
            },
            collision_count: r.bounced / self.def.base_cycle_count as f64,
            collisions: (r.bounced * r.window_steps as f64).round() as u64,
            particles_emitted: 0,
            particles_hit: 0,
            particles_exited: 0,
            particles_absorbed: 0,
            heightmap_sum: crate::model::heightmap_sum(&self.heights, self.voxel_size),
            simulated_time: r.steps as f64 * dt,
            reynolds_number: g.reynolds,
            lattice_steps: r.steps,
            converged: r.converged,
            blockage_ratio: frontal_area / (g.n[1] as f64 * g.n[2] as f64 * g.dx * g.dx),
        }
    }

    /// The lattice flow as it stands (after a lattice run), to start later evaluations from
    /// with [`Self::set_flow_state`]; `None` before the first lattice run.
    pub fn flow_state(&self) -> Option<FlowState> {
        self.lattice.as_ref().map(|lt| FlowState {
            lattice: Arc::new(lt.clone()),
        })
    }

    /// Replaces the lattice flow by `state` (taken from a tunnel of the same car size, domain
    /// and lattice settings), re-flagging the cells where the current heights differ from the
    /// design `state` was taken with. The next run starts warm from it, so the result depends
    /// on `state` and the heights only, not on what this tunnel ran before.
    pub fn set_flow_state(&mut self, state: &FlowState) -> Result<()> {
        if self.def.solver != Solver::Lattice {
            return Err(Error::invalid(
                "set_flow_state needs a tunnel with the lattice solver",
            ));
        }
        let g = self.lattice_geometry()?;
        if g != state.lattice.geometry || self.def.lattice_velocity_set != state.velocities() {
            return Err(Error::invalid(
                "the flow state is of another lattice (car size, domain, lattice settings or velocity set differ)",
            ));
        }
        let mut lt = (*state.lattice).clone();
        lt.set_heights(&self.heights, self.voxel_size)?;
        self.lattice = Some(lt);
        Ok(())
    }

    /// Newtons per lattice unit of force: `ρ Δx² (U / u_lat)²`.
    fn force_scale(&self, g: &lattice_tunnel::Geometry) -> f64 {
        let speed_ratio = self.def.air_speed() / g.u_lat;
        self.def.air_density as f64 * g.dx * g.dx * speed_ratio * speed_ratio
    }

    /// Where the last lattice run's drag acted on the car ([`DragBreakdown`]), if any.
    pub fn drag_breakdown(&self) -> Option<&DragBreakdown> {
        self.drag_breakdown.as_ref()
    }

    /// The time-averaged centre-plane flow of the last lattice run (side view), if any.
    pub fn flow_plane(&self) -> Option<&FlowPlane> {
        self.flow_plane.as_ref()
    }

    /// Lattice cell updates (cells × steps) of the last lattice run; 0 otherwise.
    pub fn cell_updates(&self) -> u64 {
        self.last_cell_updates
    }

    /// Bytes per lattice cell of the current lattice, if one is built.
    pub fn lattice_bytes_per_cell(&self) -> Option<f64> {
        self.lattice.as_ref().map(|l| l.bytes_per_cell())
    }
}
