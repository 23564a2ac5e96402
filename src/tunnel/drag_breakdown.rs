//! `DragBreakdown`: where on the car the lattice's drag acts.

use serde::Serialize;

use crate::flow::WallKind;

/// The lattice's time-mean drag on the car, N, split by where the fluid cell whose links
/// gave it touches the car ([`WallKind`]; the kinds sum to `Metrics::drag_force`), with the
/// pressure drag a cell-centred solver would report on the same cells.
///
/// On a voxel car at a coarse lattice much of the drag is taken before the faces that meet
/// the air (more than the pressure in the cell there: the air half a cell from the face still
/// carries momentum into it) and at edges and corners; as the lattice is refined those shares
/// fall. BENCHMARKS "Where the drag acts" has the measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DragBreakdown {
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
}

impl DragBreakdown {
    /// From the drag per kind (`WallKind as usize`) and the face pressures, all in N.
    pub(super) fn new(by_kind: [f64; WallKind::COUNT], front: f64, rear: f64) -> Self {
        let of = |k: WallKind| by_kind[k as usize];
        DragBreakdown {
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
        }
    }

    /// The drag of every kind of cell, N: the lattice's whole drag.
    pub fn total(&self) -> f64 {
        self.rows().iter().map(|(_, n)| n).sum()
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
