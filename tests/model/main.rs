//! Voxel cars: presets, the generated family, height-map PNGs, OBJ export, colour pictures, mesh voxelisation and
//! models in the tunnel.

#[path = "../common/mod.rs"]
mod common;

mod family;
mod heightmap;
mod image;
mod in_tunnel;
mod obj;
mod presets;
mod voxelize;
