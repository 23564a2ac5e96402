// Shared helpers of the design tests: a small car made from a height profile.
use aero::design::DesignConfig;
use aero::model::VoxelModel;
use aero::tunnel::TunnelDef;

/// A simple car: a low nose rising to a cabin, `nx` columns long on a slightly wider grid.
pub fn small_car(nx: usize) -> VoxelModel {
    let ny = (nx * 3 / 8).max(4);
    let dx = 4.0 / nx as f32;
    let mut h = vec![0.0f32; nx * ny];
    let (x0, x1) = (nx / 10, nx - nx / 10);
    let (y0, y1) = (ny / 8, ny - ny / 8);
    for j in y0..y1 {
        for i in x0..x1 {
            let t = (i - x0) as f32 / (x1 - x0) as f32;
            let profile = if t < 0.3 {
                0.25 + t * 1.0
            } else if t < 0.7 {
                0.8
            } else {
                0.6
            };
            h[j * nx + i] = (profile / dx).round() * dx;
        }
    }
    VoxelModel::from_heights(nx, ny, dx, h)
        .unwrap()
        .with_name("testcar")
}

/// A quick design configuration: few particles, small grid, short episodes.
pub fn quick_config() -> DesignConfig {
    let mut c = DesignConfig::default();
    c.env.grid_x = 4;
    c.env.grid_y = 2;
    c.env.time_horizon = 4;
    c.tunnel = TunnelDef {
        particles: 2000,
        bursts: 2,
        ..aero::design::default_training_tunnel()
    };
    c.heldout.seeds = 3;
    c.heldout.bursts = 2;
    c
}
