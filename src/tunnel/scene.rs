//! Everything a particle flight needs, fixed for one evaluation: the body, the tunnel box,
//! the inflow and the per-particle constants.

use super::body::{ColumnGrid, Hit};
use super::smooth::SmoothBody;
use super::vec3::Vec3;
use super::voxel::VoxelBody;
use super::{Surface, TunnelDef};
use crate::model::round_to_voxels;

/// In the stepped simulation, a particle still inside after this many slab-plus-tunnel
/// crossing times at the air speed counts as absorbed (trapped, e.g. in a stagnation cushion
/// of the collisional solver), so a burst ends in bounded time.
pub(crate) const STEPPED_TIME_LIMIT_CROSSINGS: f64 = 4.0;
/// The free solver costs nothing per unit of simulated time, so only a particle still inside
/// after this many crossings (slow jittered ones wander long) counts as absorbed.
pub(crate) const FREE_TIME_LIMIT_CROSSINGS: f64 = 1e6;

/// The car in one of its two representations.
pub(crate) enum Body {
    Voxel(VoxelBody),
    Smooth(SmoothBody),
}

impl Body {
    pub fn first_hit(&self, p: Vec3, v: Vec3, t_max: f64) -> Option<Hit> {
        match self {
            Body::Voxel(b) => b.first_hit(p, v, t_max),
            Body::Smooth(b) => b.first_hit(p, v, t_max),
        }
    }
    pub fn grid(&self) -> &ColumnGrid {
        match self {
            Body::Voxel(b) => &b.grid,
            Body::Smooth(b) => &b.grid,
        }
    }
    /// Projected area on the y–z plane, m².
    pub fn frontal_area(&self) -> f64 {
        match self {
            Body::Voxel(b) => {
                let g = &b.grid;
                (0..g.ny)
                    .map(|j| {
                        (0..g.nx)
                            .map(|i| g.heights[j * g.nx + i])
                            .fold(0.0, f64::max)
                    })
                    .sum::<f64>()
                    * g.dx
            }
            Body::Smooth(b) => b.frontal_area(),
        }
    }
}

/// The tunnel's box, inflow and particle constants for one evaluation.
pub(crate) struct Scene {
    pub body: Body,
    /// Particle radius, m (floor contact happens at z = radius).
    pub radius: f64,
    pub restitution: f64,
    pub friction: f64,
    /// Tunnel box: particles leave through every face but the floor.
    pub min: Vec3,
    pub max: Vec3,
    /// Emission window on the inlet plane x = min.x: y and z ranges, m.
    pub inlet_y: (f64, f64),
    pub inlet_z: (f64, f64),
    /// Mean inflow velocity, m/s.
    pub inflow: Vec3,
    /// Standard deviation of each inflow component, m/s.
    pub jitter: f64,
    /// Length of a burst's slab along x, m, and its duration, s.
    pub slab_length: f64,
    pub burst_time: f64,
    /// Below this speed a particle counts as stopped (absorbed), m/s.
    pub stop_speed: f64,
    /// A particle still inside after this long counts as absorbed, s: free solver / stepped.
    pub free_time_limit: f64,
    pub stepped_time_limit: f64,
    /// Mass of one particle's parcel of air, kg.
    pub particle_mass: f64,
    /// Car height the domain and inlet are sized for, m (top = this + the top margin).
    pub domain_height: f64,
}

impl Scene {
    /// The scene of a car with column `heights` in a domain sized for a car at least
    /// `domain_height` m tall (the car's own height when that is more).
    pub fn new(
        def: &TunnelDef,
        nx: usize,
        ny: usize,
        voxel_size: f32,
        heights: &[f32],
        domain_height: f64,
    ) -> Scene {
        let dx = voxel_size as f64;
        let radius = def.particle_radius as f64;
        let body = match def.surface {
            Surface::Voxel => {
                let h = heights
                    .iter()
                    .map(|&h| round_to_voxels(h, voxel_size) as f64)
                    .collect();
                Body::Voxel(VoxelBody::new(ColumnGrid::new(nx, ny, dx, h), radius))
            }
            Surface::Smooth => {
                let h = heights.iter().map(|&h| h as f64).collect();
                Body::Smooth(SmoothBody::new(ColumnGrid::new(nx, ny, dx, h), radius))
            }
        };
        let g = body.grid();
        let (len, wid) = g.extent();
        let speed = def.air_speed();
        let yaw = (def.yaw_deg as f64).to_radians();
        let inflow = Vec3::new(speed * yaw.cos(), speed * yaw.sin(), 0.0);
        let sized_for = g.max_height.max(domain_height).max(dx);
        let top = sized_for + def.margin_top as f64;
        let min = Vec3::new(
            -(def.margin_upstream as f64),
            -(def.margin_side as f64),
            0.0,
        );
        let max = Vec3::new(
            len + def.margin_downstream as f64,
            wid + def.margin_side as f64,
            top,
        );
        // Under yaw the inlet window shifts upstream-sideways so the flow still covers the car.
        let drift = yaw.tan() * (max.x - min.x);
        let inlet_y = if drift >= 0.0 {
            (min.y - drift, max.y)
        } else {
            (min.y, max.y - drift)
        };
        let inlet_z = (radius.min(top), top);
        let slab_length = len.max(dx);
        let burst_time = slab_length / inflow.x;
        let inlet_area = (inlet_y.1 - inlet_y.0) * (inlet_z.1 - inlet_z.0);
        let particle_mass =
            def.air_density as f64 * inflow.x * inlet_area * burst_time / def.particles as f64;
        let crossing = (max.x - min.x + slab_length) / inflow.x;
        Scene {
            body,
            radius,
            restitution: def.restitution as f64,
            friction: def.friction as f64,
            min: Vec3::new(min.x, min.y.min(inlet_y.0), min.z),
            max: Vec3::new(max.x, max.y.max(inlet_y.1), max.z),
            inlet_y,
            inlet_z,
            inflow,
            jitter: def.jitter as f64 * speed,
            slab_length,
            burst_time,
            stop_speed: 1e-3 * speed,
            free_time_limit: FREE_TIME_LIMIT_CROSSINGS * crossing,
            stepped_time_limit: STEPPED_TIME_LIMIT_CROSSINGS * crossing,
            particle_mass,
            domain_height: sized_for,
        }
    }

    /// Time until `p` moving with `v` leaves the box through any face but the floor.
    pub fn exit_time(&self, p: Vec3, v: Vec3) -> f64 {
        let axis = |p: f64, v: f64, lo: f64, hi: f64| {
            if v > 0.0 {
                ((hi - p) / v).max(0.0)
            } else if v < 0.0 {
                ((lo - p) / v).max(0.0)
            } else {
                f64::INFINITY
            }
        };
        let tz = if v.z > 0.0 {
            ((self.max.z - p.z) / v.z).max(0.0)
        } else {
            f64::INFINITY
        };
        axis(p.x, v.x, self.min.x - self.slab_length, self.max.x)
            .min(axis(p.y, v.y, self.min.y, self.max.y))
            .min(tz)
    }
}
