//! The wind tunnels against closed forms and published benchmarks: the particle tunnel's
//! physics, the lattice tunnel and the lattice solver's validation flows.

#[path = "../common/mod.rs"]
mod common;

mod flow_validation;
mod lattice;
mod physics;
