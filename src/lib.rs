//! aero: optimise vehicle shapes for aerodynamics.
//!
//! A car is a voxel height map ([`model::VoxelModel`]); a particle wind tunnel
//! ([`tunnel::Tunnel`]) fires air particles at it and measures drag, kinetic energy of the air
//! and voxel collisions ([`tunnel::Metrics`]); a PPO agent trained inside the library
//! ([`rl`]) edits the heights through a design environment ([`design`]); policies export to
//! ONNX with the Unity ML-Agents interface ([`onnx`]). Everything is reachable from C through
//! the functions in [`ffi`] and the header `include/aero.h`.
//!
//! Units are SI throughout: metres, seconds, kilograms, newtons. x is the flow direction
//! (car length), y the width, z up.

pub mod cli;
pub mod design;
pub mod error;
pub mod ffi;
pub mod flow;
pub mod memory;
pub mod model;
pub mod onnx;
pub mod rl;
pub mod rng;
pub mod safe_file;
pub mod tunnel;

pub use error::{Error, Result};

/// Library version as `MAJOR.MINOR.PATCH`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
