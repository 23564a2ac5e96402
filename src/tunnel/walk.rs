//! Grid traversal: the cells of a square 2-D grid crossed by a moving point, in order
//! (Amanatides & Woo). Both surfaces use it, at block and at column resolution.

/// Calls `visit(i, j, t0, t1)` for each cell crossed by the xy-projection of `p + v·t` for
/// `t ∈ [t_start, t_end]`, with the time interval spent in the cell, until `visit` returns
/// false. Cell `(i, j)` covers `[origin + i·cell, origin + (i+1)·cell)` on each axis; indices
/// are unbounded (callers skip cells outside their grid).
pub(crate) fn walk_cells(
    (px, py): (f64, f64),
    (vx, vy): (f64, f64),
    (origin, cell): (f64, f64),
    (t_start, t_end): (f64, f64),
    mut visit: impl FnMut(i64, i64, f64, f64) -> bool,
) {
    if t_start > t_end {
        return;
    }
    let start_x = px + vx * t_start;
    let start_y = py + vy * t_start;
    let mut i = ((start_x - origin) / cell).floor() as i64;
    let mut j = ((start_y - origin) / cell).floor() as i64;
    let (step_i, mut next_x, dt_x) = crossing(vx, start_x, i, origin, cell, t_start);
    let (step_j, mut next_y, dt_y) = crossing(vy, start_y, j, origin, cell, t_start);
    let mut t = t_start;
    loop {
        let t_out = next_x.min(next_y).min(t_end);
        if !visit(i, j, t, t_out) || t_out >= t_end {
            return;
        }
        if next_x < next_y {
            i += step_i;
            t = next_x;
            next_x += dt_x;
        } else {
            j += step_j;
            t = next_y;
            next_y += dt_y;
        }
    }
}

/// Step direction, time of the first cell-boundary crossing, and time between crossings.
fn crossing(v: f64, start: f64, k: i64, origin: f64, cell: f64, t_start: f64) -> (i64, f64, f64) {
    if v > 0.0 {
        let boundary = origin + (k + 1) as f64 * cell;
        (1, t_start + ((boundary - start) / v).max(0.0), cell / v)
    } else if v < 0.0 {
        let boundary = origin + k as f64 * cell;
        (-1, t_start + ((boundary - start) / v).max(0.0), -cell / v)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(p: (f64, f64), v: (f64, f64), t: f64) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        walk_cells(p, v, (0.0, 1.0), (0.0, t), |i, j, _, _| {
            out.push((i, j));
            true
        });
        out
    }

    #[test]
    fn straight_and_diagonal() {
        assert_eq!(
            cells((0.5, 0.5), (1.0, 0.0), 2.9),
            vec![(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        assert_eq!(cells((0.5, 0.5), (0.0, -1.0), 1.0), vec![(0, 0), (0, -1)]);
        let d = cells((0.2, 0.5), (1.0, 0.5), 2.0);
        assert_eq!(d, vec![(0, 0), (1, 0), (1, 1), (2, 1)]);
    }

    #[test]
    fn intervals_are_contiguous() {
        let mut last = 0.0;
        walk_cells(
            (0.3, 0.7),
            (0.7, -0.4),
            (0.0, 0.25),
            (0.0, 3.0),
            |_, _, t0, t1| {
                assert!((t0 - last).abs() < 1e-12 && t1 >= t0);
                last = t1;
                true
            },
        );
        assert!((last - 3.0).abs() < 1e-12);
    }
}
