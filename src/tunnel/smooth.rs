//! The `smooth` surface: the bilinear height field through the column heights taken at the
//! column centres (clamped at the grid edge), with vertical walls where the grid boundary
//! cuts it. Normals come from its gradient. A finite particle radius is applied as a vertical
//! offset of the surface (exact on flat parts, an approximation on slopes).

use super::body::{clip_axis, ColumnGrid, Hit, BLOCK};
use super::vec3::Vec3;

pub(crate) struct SmoothBody {
    pub grid: ColumnGrid,
    radius: f64,
}

impl SmoothBody {
    pub fn new(grid: ColumnGrid, radius: f64) -> Self {
        SmoothBody { grid, radius }
    }

    fn h(&self, i: i64, j: i64) -> f64 {
        let g = &self.grid;
        let i = i.clamp(0, g.nx as i64 - 1);
        let j = j.clamp(0, g.ny as i64 - 1);
        g.heights[j as usize * g.nx + i as usize]
    }

    /// Corner heights and local coordinates of the patch containing (x, y).
    fn patch(&self, x: f64, y: f64) -> ([f64; 4], f64, f64, i64, i64) {
        let dx = self.grid.dx;
        let fx = x / dx - 0.5;
        let fy = y / dx - 0.5;
        let pi = fx.floor() as i64;
        let pj = fy.floor() as i64;
        let corners = [
            self.h(pi, pj),
            self.h(pi + 1, pj),
            self.h(pi, pj + 1),
            self.h(pi + 1, pj + 1),
        ];
        (corners, fx - pi as f64, fy - pj as f64, pi, pj)
    }

    /// Surface height at (x, y) inside the grid, m.
    pub fn surface(&self, x: f64, y: f64) -> f64 {
        let ([h00, h10, h01, h11], u, v, _, _) = self.patch(x, y);
        h00 * (1.0 - u) * (1.0 - v) + h10 * u * (1.0 - v) + h01 * (1.0 - u) * v + h11 * u * v
    }

    /// Projected area on the y–z plane, m²: ∫ max_x s(x, y) dy (the maximum over x of a
    /// bilinear patch lies on a column-centre line), integrated with 16 samples per column.
    pub fn frontal_area(&self) -> f64 {
        let g = &self.grid;
        let samples = 16 * g.ny;
        let dy = g.ny as f64 * g.dx / samples as f64;
        (0..samples)
            .map(|s| {
                let y = (s as f64 + 0.5) * dy;
                (0..g.nx)
                    .map(|i| self.surface((i as f64 + 0.5) * g.dx, y))
                    .fold(0.0, f64::max)
            })
            .sum::<f64>()
            * dy
    }

    /// First contact of a particle at `p` moving with `v` within `t ∈ [0, t_max]`.
    pub fn first_hit(&self, p: Vec3, v: Vec3, t_max: f64) -> Option<Hit> {
        let g = &self.grid;
        let r = self.radius;
        if g.max_height <= 0.0 {
            return None;
        }
        let (len, wid) = g.extent();
        let (t_in, t_out) = clip_axis(p.x, v.x, 0.0, len, (0.0, t_max))
            .and_then(|s| clip_axis(p.y, v.y, 0.0, wid, s))?;
        let (t_in, t_out) =
            clip_axis(p.z, v.z, f64::NEG_INFINITY, g.max_height + r, (t_in, t_out))?;
        if let Some(hit) = self.wall_hit(p, v, t_in) {
            return Some(hit);
        }
        let mut best: Option<Hit> = None;
        let block = BLOCK as f64 * g.dx;
        super::walk::walk_cells(
            (p.x, p.y),
            (v.x, v.y),
            (0.0, block),
            (t_in, t_out),
            |bi, bj, b0, b1| {
                let z_low = (p.z + v.z * b0).min(p.z + v.z * b1);
                if z_low - r <= g.block_reach(bi, bj, true) {
                    super::walk::walk_cells(
                        (p.x, p.y),
                        (v.x, v.y),
                        (0.5 * g.dx, g.dx),
                        (b0, b1),
                        |pi, pj, c0, c1| {
                            best = self.patch_hit(p, v, pi, pj, c0, c1);
                            best.is_none()
                        },
                    );
                }
                best.is_none()
            },
        );
        best
    }

    /// A wall hit where the path enters the grid rectangle from outside below the surface.
    fn wall_hit(&self, p: Vec3, v: Vec3, t_in: f64) -> Option<Hit> {
        let g = &self.grid;
        let (len, wid) = g.extent();
        let inside = |q: Vec3| q.x > 0.0 && q.x < len && q.y > 0.0 && q.y < wid;
        if inside(p) || t_in <= 0.0 {
            return None;
        }
        let c = p.along(v, t_in);
        let s = self.surface(c.x.clamp(0.0, len), c.y.clamp(0.0, wid));
        if s <= 0.0 || c.z >= s + self.radius {
            return None;
        }
        let eps = 1e-9 * g.dx;
        let normal = if c.x <= eps {
            Vec3::new(-1.0, 0.0, 0.0)
        } else if c.x >= len - eps {
            Vec3::new(1.0, 0.0, 0.0)
        } else if c.y <= eps {
            Vec3::new(0.0, -1.0, 0.0)
        } else {
            Vec3::new(0.0, 1.0, 0.0)
        };
        (v.dot(normal) < 0.0).then(|| Hit {
            t: t_in,
            normal,
            column: g.column_at(c),
        })
    }

    /// First crossing into patch `(pi, pj)`'s surface within `[c0, c1]`.
    fn patch_hit(&self, p: Vec3, v: Vec3, pi: i64, pj: i64, c0: f64, c1: f64) -> Option<Hit> {
        let g = &self.grid;
        let (h00, h10, h01, h11) = (
            self.h(pi, pj),
            self.h(pi + 1, pj),
            self.h(pi, pj + 1),
            self.h(pi + 1, pj + 1),
        );
        if h00 <= 0.0 && h10 <= 0.0 && h01 <= 0.0 && h11 <= 0.0 {
            return None;
        }
        let a = h00;
        let b = h10 - h00;
        let c = h01 - h00;
        let d = h00 - h10 - h01 + h11;
        // Local coordinates at the patch entry and their rates.
        let start = p.along(v, c0);
        let u0 = start.x / g.dx - 0.5 - pi as f64;
        let w0 = start.y / g.dx - 0.5 - pj as f64;
        let au = v.x / g.dx;
        let aw = v.y / g.dx;
        // f(τ) = s(u, w) + r − z = q0 + q1 τ + q2 τ²; f < 0 above the surface.
        let q0 = a + b * u0 + c * w0 + d * u0 * w0 + self.radius - start.z;
        let q1 = b * au + c * aw + d * (u0 * aw + w0 * au) - v.z;
        let q2 = d * au * aw;
        let span = c1 - c0;
        let tau = if q0 >= 0.0 {
            0.0
        } else {
            first_root(q0, q1, q2, span)?
        };
        let u = u0 + au * tau;
        let w = w0 + aw * tau;
        let s = a + b * u + c * w + d * u * w;
        if s <= 1e-12 {
            return None; // on the bare floor: the floor reflects it
        }
        let sx = (b + d * w) / g.dx;
        let sy = (c + d * u) / g.dx;
        let inv = 1.0 / (1.0 + sx * sx + sy * sy).sqrt();
        let normal = Vec3::new(-sx * inv, -sy * inv, inv);
        if v.dot(normal) >= 0.0 {
            return None;
        }
        let t = c0 + tau;
        Some(Hit {
            t,
            normal,
            column: g.column_at(p.along(v, t)),
        })
    }
}

/// Smallest τ in `[0, span]` where `q0 + q1 τ + q2 τ²` (negative at 0) reaches 0.
fn first_root(q0: f64, q1: f64, q2: f64, span: f64) -> Option<f64> {
    let f_end = q0 + q1 * span + q2 * span * span;
    if q2.abs() <= 1e-14 * (q1.abs() + q0.abs()).max(1e-300) {
        if q1 <= 0.0 {
            return None;
        }
        let tau = -q0 / q1;
        return (tau <= span).then_some(tau);
    }
    let disc = q1 * q1 - 4.0 * q2 * q0;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    // Numerically stable pair of roots.
    let qq = -0.5 * (q1 + q1.signum() * sq);
    let mut roots = [qq / q2, if qq != 0.0 { q0 / qq } else { f64::INFINITY }];
    roots.sort_by(|x, y| x.total_cmp(y));
    let found = roots.into_iter().find(|&t| (0.0..=span).contains(&t));
    found.or_else(|| (f_end >= 0.0).then_some(span))
}
