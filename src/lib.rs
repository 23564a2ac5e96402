//! aero: optimise vehicle shapes for aerodynamics.
//!
//! A car is a voxel height map ([`model::VoxelModel`]); a wind tunnel ([`tunnel::Tunnel`])
//! measures drag, kinetic energy of the air and voxel collisions ([`tunnel::Metrics`]), with
//! particles (the paper's fast model) or a lattice-Boltzmann flow ([`flow`]) that sees the wake;
//! PPO trained inside the library ([`rl`]), CMA-ES or random search edit the heights through
//! the design layer ([`design`]); policies export to ONNX with the Unity ML-Agents interface
//! ([`onnx`]). Everything is reachable from C through [`ffi`] and the header `include/aero.h`.
//! `docs/ARCHITECTURE.md` in the repository maps the modules and the rules of the C ABI.
//!
//! Units are SI throughout: metres, seconds, kilograms, newtons. x is the flow direction
//! (car length), y the width, z up.
//!
//! From Rust, depend on the library without the command line's crates:
//! `aero = { version = "0.1", default-features = false, features = ["onnxruntime"] }`.
//!
//! ```
//! use aero::model::VoxelModel;
//! use aero::tunnel::{Tunnel, TunnelDef};
//!
//! let car = VoxelModel::preset("f1", 32)?;
//! let def = TunnelDef { particles: 4096, bursts: 1, ..TunnelDef::default() };
//! let mut tunnel = Tunnel::new(&car, &def)?;
//! let metrics = tunnel.run()?;
//! assert!(metrics.drag_force > 0.0); // N
//!
//! // A short CMA-ES design run in the same tunnel, scored by the default objective.
//! let mut config = aero::design::DesignConfig::default();
//! config.tunnel = def;
//! config.heldout.seeds = 2;
//! let spec = aero::design::RunSpec::for_evaluations(aero::design::Method::Cmaes, 65, 1, config);
//! let outcome = aero::design::run(&car, &spec, &mut |_| true)?;
//! println!("drag change {:+.1} %", outcome.report.improvement_pct.drag_force);
//! # Ok::<(), aero::Error>(())
//! ```

pub mod design;
pub mod error;
pub mod ffi;
pub mod flow;
pub mod memory;
pub mod model;
pub mod onnx;
pub mod read_file;
pub mod rl;
pub mod rng;
pub mod safe_file;
pub mod tunnel;

pub use error::{Error, Invalid, Result};

/// Library version as `MAJOR.MINOR.PATCH`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
