//! Resource limits, as C constants. Each is checked before anything is allocated, and a value
//! past it is `AERO_ERROR_INVALID_ARGUMENT` (or `AERO_ERROR_FORMAT` for a file). The values
//! repeat the library's own constants; a test keeps them equal.

/// Most particles per burst (`AeroTunnelDef.particles`), free solver: 16 777 216.
pub const AERO_MAX_PARTICLES: u32 = 16_777_216;
/// Most particles per burst of the collisional solver (it stores them): 4 194 304.
pub const AERO_MAX_COLLISIONAL_PARTICLES: u32 = 4_194_304;
/// Most bursts per evaluation (`AeroTunnelDef.bursts`): 65 536.
pub const AERO_MAX_BURSTS: u32 = 65_536;
/// Most particle flights per evaluation, `particles * bursts`: 4 294 967 296.
pub const AERO_MAX_PARTICLE_FLIGHTS: u64 = 4_294_967_296;
/// Largest particle radius in voxel sizes (`particle_radius / voxel_size`): 4.
pub const AERO_MAX_RADIUS_VOXELS: f32 = 4.0;
/// Largest clearance margin of a tunnel, m: 100.
pub const AERO_MAX_MARGIN: f32 = 100.0;
/// Largest air density, kg/m^3: 1000.
pub const AERO_MAX_AIR_DENSITY: f32 = 1000.0;
/// Most columns per side of a model (and pixels per side of a height-map PNG): 8192.
pub const AERO_MAX_GRID_SIDE: u32 = 8192;
/// Most columns of a model, `nx * ny` (and pixels of a height-map or mask PNG, checked
/// from the header before decoding): 4 194 304.
pub const AERO_MAX_COLUMNS: u32 = 4_194_304;
/// Smallest voxel size (column width), m: 0.0001.
pub const AERO_MIN_VOXEL_SIZE: f32 = 0.0001;
/// Largest voxel size (column width), m: 10.
pub const AERO_MAX_VOXEL_SIZE: f32 = 10.0;
/// Tallest column (and `aero_tunnel_reserve_height`), m: 1000.
pub const AERO_MAX_HEIGHT: f32 = 1000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_limits_equal_the_library_limits() {
        use crate::{model, tunnel};
        assert_eq!(AERO_MAX_PARTICLES, tunnel::MAX_PARTICLES);
        assert_eq!(
            AERO_MAX_COLLISIONAL_PARTICLES,
            tunnel::MAX_COLLISIONAL_PARTICLES
        );
        assert_eq!(AERO_MAX_BURSTS, tunnel::MAX_BURSTS);
        assert_eq!(AERO_MAX_PARTICLE_FLIGHTS, tunnel::MAX_PARTICLE_FLIGHTS);
        assert_eq!(AERO_MAX_RADIUS_VOXELS, tunnel::MAX_RADIUS_VOXELS);
        assert_eq!(AERO_MAX_MARGIN, tunnel::MAX_MARGIN);
        assert_eq!(AERO_MAX_AIR_DENSITY, tunnel::MAX_AIR_DENSITY);
        assert_eq!(AERO_MAX_GRID_SIDE as usize, model::MAX_GRID_SIDE);
        assert_eq!(AERO_MAX_COLUMNS as usize, model::MAX_COLUMNS);
        assert_eq!(
            (AERO_MIN_VOXEL_SIZE, AERO_MAX_VOXEL_SIZE),
            model::VOXEL_SIZE_RANGE
        );
        assert_eq!(AERO_MAX_HEIGHT, model::MAX_HEIGHT);
    }
}
