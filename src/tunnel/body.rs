//! The car as particles see it: a solid standing on the floor, queried for the first contact
//! of a moving sphere. Two representations share the column grid and its block pyramid.

use super::vec3::Vec3;

/// First contact of a moving particle with the car.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    /// Time from the query position, s.
    pub t: f64,
    /// Outward unit surface normal at the contact.
    pub normal: Vec3,
    /// Column `(i, j)` credited with the collision (heat map), as `j·nx + i`.
    pub column: usize,
}

/// Side of the square blocks used to skip empty space, in columns.
pub(crate) const BLOCK: usize = 8;

/// Column heights with a one-level max pyramid: the max height of every `BLOCK × BLOCK` block
/// and its eight neighbours, so a particle whose height stays above it can skip the block.
pub(crate) struct ColumnGrid {
    pub nx: usize,
    pub ny: usize,
    /// Column width, m.
    pub dx: f64,
    /// Column heights, m, `[ny][nx]`.
    pub heights: Vec<f64>,
    pub max_height: f64,
    bnx: usize,
    bny: usize,
    block_max: Vec<f64>,
    dilated_block_max: Vec<f64>,
}

impl ColumnGrid {
    pub fn new(nx: usize, ny: usize, dx: f64, heights: Vec<f64>) -> Self {
        let bnx = nx.div_ceil(BLOCK);
        let bny = ny.div_ceil(BLOCK);
        let mut block_max = vec![0.0f64; bnx * bny];
        for j in 0..ny {
            for i in 0..nx {
                let b = (j / BLOCK) * bnx + i / BLOCK;
                block_max[b] = block_max[b].max(heights[j * nx + i]);
            }
        }
        let mut dilated = vec![0.0f64; bnx * bny];
        for bj in 0..bny {
            for bi in 0..bnx {
                let mut m = 0.0f64;
                for nj in bj.saturating_sub(1)..(bj + 2).min(bny) {
                    for ni in bi.saturating_sub(1)..(bi + 2).min(bnx) {
                        m = m.max(block_max[nj * bnx + ni]);
                    }
                }
                dilated[bj * bnx + bi] = m;
            }
        }
        let max_height = heights.iter().copied().fold(0.0, f64::max);
        ColumnGrid {
            nx,
            ny,
            dx,
            heights,
            max_height,
            bnx,
            bny,
            block_max,
            dilated_block_max: dilated,
        }
    }

    /// Height of column `(i, j)`, 0 outside the grid.
    pub fn height(&self, i: i64, j: i64) -> f64 {
        if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
            0.0
        } else {
            self.heights[j as usize * self.nx + i as usize]
        }
    }

    /// Highest column a particle centred in block `(bi, bj)` can touch: the block's own
    /// maximum when `dilated` is false (points in a voxel grid), else the maximum over the
    /// block and its neighbours (spheres, or patches offset by half a column). 0 outside.
    pub fn block_reach(&self, bi: i64, bj: i64, dilated: bool) -> f64 {
        if dilated {
            let bi = bi.clamp(0, self.bnx as i64 - 1) as usize;
            let bj = bj.clamp(0, self.bny as i64 - 1) as usize;
            self.dilated_block_max[bj * self.bnx + bi]
        } else if bi < 0 || bj < 0 || bi >= self.bnx as i64 || bj >= self.bny as i64 {
            0.0
        } else {
            self.block_max[bj as usize * self.bnx + bi as usize]
        }
    }

    /// Length and width of the grid, m.
    pub fn extent(&self) -> (f64, f64) {
        (self.nx as f64 * self.dx, self.ny as f64 * self.dx)
    }

    /// The heat-map column under point `p` (clamped into the grid).
    pub fn column_at(&self, p: Vec3) -> usize {
        let i = ((p.x / self.dx).floor() as i64).clamp(0, self.nx as i64 - 1) as usize;
        let j = ((p.y / self.dx).floor() as i64).clamp(0, self.ny as i64 - 1) as usize;
        j * self.nx + i
    }
}

/// Parameter interval `[lo, hi]` over which `p + v·t` lies within `[min, max]` on one axis,
/// intersected with the incoming interval; `None` when empty.
pub(crate) fn clip_axis(
    p: f64,
    v: f64,
    min: f64,
    max: f64,
    (lo, hi): (f64, f64),
) -> Option<(f64, f64)> {
    let (a, b) = if v == 0.0 {
        if p < min || p > max {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let t1 = (min - p) / v;
        let t2 = (max - p) / v;
        (t1.min(t2), t1.max(t2))
    };
    let (lo, hi) = (lo.max(a), hi.min(b));
    (lo <= hi).then_some((lo, hi))
}
