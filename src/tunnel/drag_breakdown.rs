//! `DragBreakdown`: where on the car the lattice's drag acts, by both of its estimates.

use serde::Serialize;

use super::surface_probes::FaceForces;
use crate::flow::WallKind;

/// The lattice's time-mean drag on the car, N, two ways: the momentum its bounce-back links
/// exchange with the car (`Metrics::drag_force`), split by where the fluid cell whose links
/// gave it touches the car ([`WallKind`]), and the forces on the car's faces (pressure across
/// the stream, the law of the wall's stress along it), as a cell-centred finite-volume solver
/// with a wall function takes them on the same cells.
///
/// On a voxel car at a coarse lattice the momentum exchange takes much more before the faces
/// that meet the air (the air half a cell from the face still carries momentum into it) and
/// at edges and corners; that excess falls as 1/k with the cells per voxel k. The face drag
/// has no such term and is 7–22 % from OpenFOAM's on the same cells where the momentum
/// exchange is twice it, but it is not the tunnel's drag: a design loop run on it finds
/// shapes that lower the lattice's face pressures and not OpenFOAM's (−29 % against −3 %, where
/// the momentum exchange's loop gets −15 % against −7 %). BENCHMARKS "Where the drag acts" and
/// "The face drag as the design loop's objective" have the measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DragBreakdown {
    /// The momentum the bounce-back links exchange with the car along x, N: the sum of the
    /// kinds below, and `Metrics::drag_force`.
    pub momentum_exchange: f64,
    /// The drag on the faces: `face_pressure_drag + face_friction`, N.
    pub face_drag: f64,
    /// Before faces that meet the oncoming air (solid straight downstream only).
    pub front: f64,
    /// Behind faces that look downstream (solid straight upstream only).
    pub rear: f64,
    /// Over flat sides, tops and undersides away from their edges: the friction.
    pub flat: f64,
    /// Over sides and tops beside an edge.
    pub flat_at_edge: f64,
    /// Off convex edges and corners (solid along diagonals only).
    pub convex: f64,
    /// In concave corners.
    pub concave: f64,
    /// In gaps one cell wide.
    pub gap: f64,
    /// Cells that reach the car only across a face of the tunnel (by a mirror rule).
    pub across_faces: f64,
    /// Σ p A over the faces towards −x minus over those towards +x, each face with the
    /// time-mean gauge pressure of the fluid cell before it: what a finite-volume solver with
    /// zero-gradient pressure at the wall calls pressure drag on the same cells, N.
    pub face_pressure_drag: f64,
    /// Σ p A over the faces towards −x, N.
    pub front_face_pressure: f64,
    /// Σ p A over the faces towards +x, N (a suction is negative).
    pub rear_face_pressure: f64,
    /// Σ τ_x A over the faces along the stream (sides and tops), each with Spalding's law of
    /// the wall for the speed of the fluid cell before it: the friction drag, N.
    pub face_friction: f64,
}

impl DragBreakdown {
    /// From the drag per kind (`WallKind as usize`) and the face forces, all in N.
    pub(super) fn new(by_kind: [f64; WallKind::COUNT], faces: FaceForces) -> Self {
        let (front, rear) = (faces.front, faces.rear);
        let of = |k: WallKind| by_kind[k as usize];
        DragBreakdown {
            momentum_exchange: by_kind.iter().sum(),
            face_drag: faces.drag(),
            front: of(WallKind::Front),
            rear: of(WallKind::Rear),
            flat: of(WallKind::Flat),
            flat_at_edge: of(WallKind::FlatAtEdge),
            convex: of(WallKind::Convex),
            concave: of(WallKind::Concave),
            gap: of(WallKind::Gap),
            across_faces: of(WallKind::Away),
            face_pressure_drag: front - rear,
            front_face_pressure: front,
            rear_face_pressure: rear,
            face_friction: faces.friction,
        }
    }

    /// `(name, N)` of each kind of cell, for reports.
    pub fn rows(&self) -> [(&'static str, f64); 8] {
        [
            ("front", self.front),
            ("rear", self.rear),
            ("flat", self.flat),
            ("flat_at_edge", self.flat_at_edge),
            ("convex", self.convex),
            ("concave", self.concave),
            ("gap", self.gap),
            ("across_faces", self.across_faces),
        ]
    }
}
