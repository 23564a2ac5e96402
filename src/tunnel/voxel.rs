//! The `voxel` surface: the car as a union of axis-aligned column boxes `[i·dx,(i+1)·dx) ×
//! [j·dx,(j+1)·dx) × [0, h]`, heights rounded to whole voxels. A sphere of radius `r` meets
//! the box grown by `r` (a rounded box); at edges and corners the normal comes from the
//! closest point, so a finite radius rounds the steps.

use super::body::{clip_axis, ColumnGrid, Hit, BLOCK};
use super::vec3::Vec3;

pub(crate) struct VoxelBody {
    pub grid: ColumnGrid,
    /// Running maximum of the heights along each row, `[ny][nx]`: the first column a
    /// particle flying straight down a row meets is found by binary search.
    row_prefix_max: Vec<f64>,
    /// Particle radius, m.
    radius: f64,
    /// Columns on each side that a sphere centred in a column can touch.
    reach: i64,
}

/// Relative tolerance (of the column width) for contact and for leaving a surface.
const CONTACT_TOL: f64 = 1e-9;

impl VoxelBody {
    pub fn new(grid: ColumnGrid, radius: f64) -> Self {
        let reach = (radius / grid.dx).ceil() as i64;
        let mut row_prefix_max = grid.heights.clone();
        for row in row_prefix_max.chunks_mut(grid.nx) {
            for i in 1..row.len() {
                row[i] = row[i].max(row[i - 1]);
            }
        }
        VoxelBody {
            grid,
            row_prefix_max,
            radius,
            reach,
        }
    }

    /// First contact of a sphere at `p` moving with `v` within `t ∈ [0, t_max]`.
    pub fn first_hit(&self, p: Vec3, v: Vec3, t_max: f64) -> Option<Hit> {
        let g = &self.grid;
        let r = self.radius;
        if g.max_height <= 0.0 {
            return None;
        }
        let (len, wid) = g.extent();
        let span = clip_axis(p.x, v.x, -r, len + r, (0.0, t_max))
            .and_then(|s| clip_axis(p.y, v.y, -r, wid + r, s))
            .and_then(|s| clip_axis(p.z, v.z, f64::NEG_INFINITY, g.max_height + r, s))?;
        if r == 0.0 && v.y == 0.0 && v.z == 0.0 {
            if let Some(answer) = self.along_row(p, v, t_max) {
                return answer;
            }
        }
        let mut best: Option<Hit> = None;
        let block = BLOCK as f64 * g.dx;
        super::walk::walk_cells(
            (p.x, p.y),
            (v.x, v.y),
            (0.0, block),
            span,
            |bi, bj, b0, b1| {
                if best.is_some_and(|h| h.t <= b0) {
                    return false;
                }
                let z_low = (p.z + v.z * b0).min(p.z + v.z * b1);
                if z_low - r <= g.block_reach(bi, bj, r > 0.0) {
                    self.walk_columns(p, v, (b0, b1), &mut best);
                }
                !best.is_some_and(|h| h.t <= b1)
            },
        );
        best
    }

    /// Exact shortcut for a point moving straight along x (the cold beam's first flight and
    /// its rebound): `Some(answer)` when the row's running maximum decides it, `None` to
    /// fall back to the general walk.
    fn along_row(&self, p: Vec3, v: Vec3, t_max: f64) -> Option<Option<Hit>> {
        let g = &self.grid;
        let j = (p.y / g.dx).floor();
        if j < 0.0 || j >= g.ny as f64 || p.z > g.max_height {
            return Some(None);
        }
        let j = j as usize;
        let row = &self.row_prefix_max[j * g.nx..(j + 1) * g.nx];
        if v.x > 0.0 && p.x <= 0.0 {
            // Upstream of the grid: the first column at least as tall as the particle's height.
            let i = row.partition_point(|&h| h < p.z);
            if i == g.nx {
                return Some(None);
            }
            let t = (i as f64 * g.dx - p.x) / v.x;
            return Some((t <= t_max).then_some(Hit {
                t,
                normal: Vec3::new(-1.0, 0.0, 0.0),
                column: j * g.nx + i,
            }));
        }
        if v.x < 0.0 {
            // Flying back upstream: clear when every column up to here is lower.
            let i = (p.x / g.dx).floor();
            if i < 0.0 {
                return Some(None);
            }
            if (i as usize) < g.nx && row[i as usize] < p.z {
                return Some(None);
            }
        }
        None
    }

    fn walk_columns(&self, p: Vec3, v: Vec3, span: (f64, f64), best: &mut Option<Hit>) {
        let g = &self.grid;
        let k = self.reach;
        let r = self.radius;
        super::walk::walk_cells((p.x, p.y), (v.x, v.y), (0.0, g.dx), span, |i, j, c0, c1| {
            if best.is_some_and(|h| h.t <= c0) {
                return false;
            }
            let z_low = (p.z + v.z * c0).min(p.z + v.z * c1) - r;
            for nj in j - k..=j + k {
                for ni in i - k..=i + k {
                    let h = g.height(ni, nj);
                    if h <= 0.0 || z_low > h {
                        continue;
                    }
                    let t_limit = best.map_or(span.1, |b| b.t.min(span.1));
                    if let Some(hit) = self.sweep_column(p, v, ni, nj, h, t_limit) {
                        if best.is_none_or(|b| hit.t < b.t) {
                            *best = Some(hit);
                        }
                    }
                }
            }
            true
        });
    }

    /// First contact within `[0, t_limit]` of the sphere with column `(i, j)` of height `h`.
    fn sweep_column(&self, p: Vec3, v: Vec3, i: i64, j: i64, h: f64, t_limit: f64) -> Option<Hit> {
        let g = &self.grid;
        let r = self.radius;
        let lo = Vec3::new(i as f64 * g.dx, j as f64 * g.dx, 0.0);
        let hi = Vec3::new(lo.x + g.dx, lo.y + g.dx, h);
        let column = j as usize * g.nx + i as usize;
        // Slab test against the box grown by r; remember which face was entered.
        let mut t_enter = 0.0f64;
        let mut t_exit = t_limit;
        let mut entry_normal = Vec3::ZERO;
        let axes = [
            (p.x, v.x, lo.x - r, hi.x + r, Vec3::new(1.0, 0.0, 0.0)),
            (p.y, v.y, lo.y - r, hi.y + r, Vec3::new(0.0, 1.0, 0.0)),
            (
                p.z,
                v.z,
                f64::NEG_INFINITY,
                hi.z + r,
                Vec3::new(0.0, 0.0, 1.0),
            ),
        ];
        for (pa, va, min, max, axis) in axes {
            if va == 0.0 {
                if pa < min || pa > max {
                    return None;
                }
                continue;
            }
            let (t_near, t_far, n) = if va > 0.0 {
                ((min - pa) / va, (max - pa) / va, -axis)
            } else {
                ((max - pa) / va, (min - pa) / va, axis)
            };
            if t_near > t_enter {
                t_enter = t_near;
                entry_normal = n;
            }
            t_exit = t_exit.min(t_far);
            if t_enter > t_exit {
                return None;
            }
        }
        let tol = CONTACT_TOL * g.dx;
        if r == 0.0 {
            if entry_normal == Vec3::ZERO {
                // Starts inside (numerical): push out through the face nearest to it.
                let n = nearest_face_normal(p, lo, hi);
                return (v.dot(n) < 0.0).then_some(Hit {
                    t: 0.0,
                    normal: n,
                    column,
                });
            }
            return Some(Hit {
                t: t_enter,
                normal: entry_normal,
                column,
            });
        }
        // Rounded box: march by the distance to the box (exact on faces, converging at
        // edges and corners), starting where the grown box is entered.
        let mut t = t_enter;
        let speed = v.norm();
        for _ in 0..64 {
            let c = p.along(v, t);
            let q = Vec3::new(
                c.x.clamp(lo.x, hi.x),
                c.y.clamp(lo.y, hi.y),
                c.z.clamp(lo.z, hi.z),
            );
            let d_vec = c - q;
            let d = d_vec.norm();
            if d <= r + tol {
                let normal = if d > 1e-12 {
                    d_vec * (1.0 / d)
                } else if entry_normal != Vec3::ZERO {
                    entry_normal
                } else {
                    nearest_face_normal(c, lo, hi)
                };
                if v.dot(normal) >= 0.0 {
                    return None; // touching but leaving
                }
                return Some(Hit { t, normal, column });
            }
            t += (d - r) / speed;
            if t > t_exit {
                return None;
            }
        }
        None
    }
}

/// Outward normal of the face of box `[lo, hi]` nearest to `c` (bottom face excluded).
fn nearest_face_normal(c: Vec3, lo: Vec3, hi: Vec3) -> Vec3 {
    let candidates = [
        (c.x - lo.x, Vec3::new(-1.0, 0.0, 0.0)),
        (hi.x - c.x, Vec3::new(1.0, 0.0, 0.0)),
        (c.y - lo.y, Vec3::new(0.0, -1.0, 0.0)),
        (hi.y - c.y, Vec3::new(0.0, 1.0, 0.0)),
        (hi.z - c.z, Vec3::new(0.0, 0.0, 1.0)),
    ];
    candidates
        .iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|c| c.1)
        .unwrap_or(Vec3::new(0.0, 0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix;

    /// A rough random car: the row shortcut must agree with the general walk.
    #[test]
    fn row_shortcut_agrees_with_the_grid_walk() {
        let (nx, ny, dx) = (40usize, 12usize, 0.1f64);
        let mut rng = SplitMix::keyed(5, 0, 0);
        let heights: Vec<f64> = (0..nx * ny)
            .map(|_| {
                if rng.next_f64() < 0.3 {
                    0.0
                } else {
                    (rng.next_f64() * 8.0).round() * dx
                }
            })
            .collect();
        let body = VoxelBody::new(ColumnGrid::new(nx, ny, dx, heights), 0.0);
        let mut checked = 0;
        for k in 0..4000 {
            let y = rng.next_f64() * ny as f64 * dx;
            let z = rng.next_f64() * 0.9;
            let (x, vx) = if k % 2 == 0 {
                (-0.5, 3.0)
            } else {
                (rng.next_f64() * nx as f64 * dx, -3.0)
            };
            let p = Vec3::new(x, y, z);
            let exact = body.first_hit(p, Vec3::new(vx, 0.0, 0.0), 10.0);
            // A vanishing vertical speed takes the general path along (numerically) the same line.
            let walked = body.first_hit(p, Vec3::new(vx, 0.0, 1e-300), 10.0);
            match (exact, walked) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    assert!((a.t - b.t).abs() < 1e-12, "{p:?}: {a:?} vs {b:?}");
                    assert_eq!(a.column, b.column);
                    checked += 1;
                }
                (a, b) => panic!("{p:?} vx={vx}: shortcut {a:?}, walk {b:?}"),
            }
        }
        assert!(checked > 1000);
    }
}
