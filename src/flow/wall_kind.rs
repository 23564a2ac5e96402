//! `WallKind`: where a fluid cell touches the solid, so the momentum its links give the
//! solid can be told apart by place.
//!
//! On a voxel body most of the drag at a coarse lattice is not pressure on flat faces: the
//! cells before the upstream faces, at edges and in corners carry it. The kind of each cell
//! next to a solid is fixed by which of its neighbours are solid, so it is found once per
//! mask (`update_gathers`) and the gather adds each cell's share to its kind's sum.

use super::stencil::Stencil;

/// Where a fluid cell touches the solid, from the solid cells among its neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum WallKind {
    /// No solid neighbour inside the box (a solid reached only across a face rule, or none).
    #[default]
    Away = 0,
    /// Solid straight downstream (+x) and along no other axis: before a face that meets the
    /// oncoming air.
    Front,
    /// Solid straight upstream (−x) only: behind a face that looks downstream.
    Rear,
    /// Solid straight across y or z only, with every link towards that face solid: a flat
    /// side, top or underside away from its edges.
    Flat,
    /// As [`Self::Flat`], but some link towards the face reaches air: beside an edge.
    FlatAtEdge,
    /// No solid straight across any axis, only along diagonals: off a convex edge or corner.
    Convex,
    /// Solid straight across two or three axes, none on both sides: in a concave corner.
    Concave,
    /// Solid on both sides along some axis: in a gap one cell wide.
    Gap,
}

impl WallKind {
    /// Number of kinds.
    pub const COUNT: usize = 8;

    /// Whether the cell has a solid neighbour inside the box.
    #[inline(always)]
    pub fn at_wall(self) -> bool {
        self != WallKind::Away
    }

    /// The kind of a fluid cell whose links `k` reach a solid cell where `solid(k)` (by the
    /// stencil's directions `c_k`, pointing from the cell to the neighbour).
    pub fn classify<const Q: usize>(s: &Stencil<Q>, solid: impl Fn(usize) -> bool) -> Self {
        // Per axis, the sides (bit 0: −, bit 1: +) with a solid straight across.
        let mut sides = [0u8; 3];
        let mut any = false;
        for k in 1..Q {
            if !solid(k) {
                continue;
            }
            any = true;
            let c = s.c[k];
            if c.iter().filter(|&&v| v != 0).count() == 1 {
                let a = c.iter().position(|&v| v != 0).expect("one axis");
                sides[a] |= if c[a] > 0 { 2 } else { 1 };
            }
        }
        if !any {
            return WallKind::Away;
        }
        if sides.contains(&3) {
            return WallKind::Gap;
        }
        match sides.iter().filter(|&&v| v != 0).count() {
            0 => WallKind::Convex,
            1 => {
                let a = (0..3).find(|&a| sides[a] != 0).expect("one axis");
                let sign = if sides[a] == 2 { 1 } else { -1 };
                match (a, sign) {
                    (0, 1) => WallKind::Front,
                    (0, _) => WallKind::Rear,
                    _ => {
                        let towards = (1..Q).filter(|&k| s.c[k][a] == sign);
                        if towards.clone().all(&solid) {
                            WallKind::Flat
                        } else {
                            WallKind::FlatAtEdge
                        }
                    }
                }
            }
            _ => WallKind::Concave,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{D3Q19, D3Q27};

    /// The kind of the cell at `p` among the solid cells `solid(x, y, z)` (coordinates may
    /// step below zero: outside is air).
    fn kind_at<const Q: usize>(
        s: &Stencil<Q>,
        solid: &impl Fn(i32, i32, i32) -> bool,
        p: [i32; 3],
    ) -> WallKind {
        WallKind::classify(s, |k| {
            let c = s.c[k];
            solid(p[0] + c[0], p[1] + c[1], p[2] + c[2])
        })
    }

    #[test]
    fn the_cells_around_a_cube_on_a_floor_get_their_kinds() {
        // A cube of 3 cells (x, y in 2..=4, z in 1..=3) on a floor of solid cells (z = 0),
        // and a post two cells tall at x = 6, y = 3: one cell of air between it and the
        // cube's rear face.
        let solid = |x: i32, y: i32, z: i32| {
            let cube = (2..=4).contains(&x) && (2..=4).contains(&y) && (1..=3).contains(&z);
            let post = x == 6 && y == 3 && (1..=2).contains(&z);
            z == 0 || cube || post
        };
        let cases = [
            ([1, 3, 2], WallKind::Front),
            ([3, 3, 4], WallKind::Flat),
            ([2, 3, 4], WallKind::FlatAtEdge),
            ([1, 3, 4], WallKind::Convex),
            ([1, 3, 1], WallKind::Concave),
            ([5, 3, 2], WallKind::Gap),
            ([5, 3, 3], WallKind::Rear),
            ([3, 3, 6], WallKind::Away),
        ];
        for (p, want) in cases {
            assert_eq!(kind_at(&D3Q19, &solid, p), want, "D3Q19 at {p:?}");
            assert_eq!(kind_at(&D3Q27, &solid, p), want, "D3Q27 at {p:?}");
        }
    }
}
