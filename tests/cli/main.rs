//! The `aero` command line: evaluate, voxelize, train and its fault tolerance (signals, full
//! disks, damaged checkpoints).

#[path = "../common/mod.rs"]
mod common;

mod evaluate;
mod fault_tolerance;
mod interrupt;
mod train;
mod voxelize;
