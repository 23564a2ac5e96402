//! The bindings' own test suites: Python (and the wheel), C# under Mono, Blender via `bpy`.

#[path = "../common/mod.rs"]
mod common;

mod blender;
mod csharp;
mod python;
mod wheel;
