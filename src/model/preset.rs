//! Built-in procedural cars standing in for the paper's three models.
//!
//! Each car is a plan-view shape function: for a point `x` metres behind the nose and `y`
//! metres off the centre line it returns the height of the bodywork and of the wheels there.
//! The grid samples that function at column centres and rounds to whole voxels, so every
//! resolution shows the same car. Margins: one empty column before the nose, after the tail
//! and at each side.

use std::ops::RangeInclusive;

use super::VoxelModel;
use crate::{Error, Result};

/// The built-in cars, accepted by [`VoxelModel::preset`].
pub const PRESETS: &[&str] = &["f1", "duesen-bayern", "corvette-c8"];

/// Simple bodies of equal length, width and frontal area (6 m × 2 m × 1.5 m boxes) that differ
/// only in their side profile, also accepted by [`VoxelModel::preset`]: they check that a tunnel
/// sees shape, and they are the cross-checks' plainest cases. `blunt-body` is the box;
/// `tapered-body` slopes its last 40 % down to a third of the height (a 23° slant);
/// `streamlined-body` adds an elliptic nose over the first quarter to that tail.
pub const BODIES: &[&str] = &["blunt-body", "tapered-body", "streamlined-body"];

/// Accepted `nx` (columns along the car) for presets.
pub const NX_RANGE: RangeInclusive<usize> = 16..=2048;

/// Empty columns around the car at each end and each side.
const MARGIN: usize = 1;

/// Heights at one plan-view point, m (0 = nothing there).
#[derive(Clone, Copy, Default)]
pub(super) struct Sample {
    /// Top of the bodywork, m.
    pub(super) body: f32,
    /// Top of a tyre, m (such columns are not editable where the tyre is the taller).
    pub(super) wheel: f32,
}

/// Overall size and shape function of a car.
struct CarSpec {
    /// Nose to tail, m.
    length: f32,
    /// Overall width, m.
    width: f32,
    /// Tallest point, m.
    height: f32,
    /// `(x from the nose, |y| from the centre line)` in metres → heights.
    shape: fn(f32, f32) -> Sample,
}

fn spec(name: &str) -> Option<CarSpec> {
    match name {
        "f1" => Some(CarSpec {
            length: 5.6,
            width: 2.0,
            height: 0.95,
            shape: f1,
        }),
        "duesen-bayern" => Some(CarSpec {
            length: 5.5,
            width: 2.1,
            height: 1.3,
            shape: duesen_bayern,
        }),
        "corvette-c8" => Some(CarSpec {
            length: 4.63,
            width: 1.93,
            height: 1.23,
            shape: corvette_c8,
        }),
        "blunt-body" => Some(body_spec(blunt_body)),
        "tapered-body" => Some(body_spec(tapered_body)),
        "streamlined-body" => Some(body_spec(streamlined_body)),
        _ => None,
    }
}

/// Builds preset `name` with `nx` columns along x.
pub(super) fn build(name: &str, nx: usize) -> Result<VoxelModel> {
    let spec = spec(name).ok_or_else(|| {
        Error::invalid(format!(
            "unknown car preset {name:?}; valid presets: {}, {}",
            PRESETS.join(", "),
            BODIES.join(", ")
        ))
    })?;
    check_nx(nx, "car presets")?;
    voxelise(name, nx, spec.length, spec.width, spec.height, &spec.shape)
}

/// Checks `nx` against [`NX_RANGE`]; `what` names the cars in the message.
pub(super) fn check_nx(nx: usize, what: &str) -> Result<()> {
    if NX_RANGE.contains(&nx) {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "nx = {nx} is outside {}..={} for {what}",
            NX_RANGE.start(),
            NX_RANGE.end()
        )))
    }
}

/// Samples a plan-view shape function (`(x from the nose, |y| from the centre line)` in
/// metres → heights) at the column centres of an `nx`-column grid: the car `length` m long
/// fills all but the margins, `width` m across, heights rounded to whole voxels (at least one
/// where anything is present, at most `height` m). `nx` must be within [`NX_RANGE`].
pub(super) fn voxelise(
    name: &str,
    nx: usize,
    length: f32,
    width: f32,
    height: f32,
    shape: &dyn Fn(f32, f32) -> Sample,
) -> Result<VoxelModel> {
    check_nx(nx, "cars")?;
    let inner_x = nx - 2 * MARGIN;
    let dx = length / inner_x as f32;
    let inner_y = ((width / dx).round() as usize).max(1);
    let ny = inner_y + 2 * MARGIN;
    // Column centres map onto the design width exactly, whatever the rounding of `inner_y`.
    let y_scale = width / (inner_y as f32 * dx);
    let max_voxels = (height / dx).round().max(1.0);

    let mut heights = vec![0.0f32; nx * ny];
    let mut editable = vec![false; nx * ny];
    for j in MARGIN..MARGIN + inner_y {
        let yc = ((j - MARGIN) as f32 + 0.5) * dx - 0.5 * inner_y as f32 * dx;
        let y = yc.abs() * y_scale;
        for i in MARGIN..MARGIN + inner_x {
            let x = ((i - MARGIN) as f32 + 0.5) * dx;
            let s = shape(x, y);
            let h = s.body.max(s.wheel).min(height);
            if h <= 0.0 {
                continue;
            }
            // Anything present occupies at least one voxel, so thin parts survive coarse grids.
            let voxels = (h / dx).round().clamp(1.0, max_voxels);
            let k = j * nx + i;
            heights[k] = voxels * dx;
            editable[k] = s.body > s.wheel;
        }
    }
    VoxelModel::from_heights(nx, ny, dx, heights)?
        .with_name(name)
        .with_editable(editable)
}

const BODY_LENGTH: f32 = 6.0;
const BODY_HEIGHT: f32 = 1.5;

fn body_spec(shape: fn(f32, f32) -> Sample) -> CarSpec {
    CarSpec {
        length: BODY_LENGTH,
        width: 2.0,
        height: BODY_HEIGHT,
        shape,
    }
}

fn body_sample(profile: f32) -> Sample {
    Sample {
        body: BODY_HEIGHT * profile,
        wheel: 0.0,
    }
}

fn blunt_body(_x: f32, _y: f32) -> Sample {
    body_sample(1.0)
}

/// Linear taper over the last 40 %, down to a third of the height.
fn tail_profile(x: f32) -> f32 {
    1.0 - frac(x, 0.6 * BODY_LENGTH, BODY_LENGTH) * (2.0 / 3.0)
}

fn tapered_body(x: f32, _y: f32) -> Sample {
    body_sample(tail_profile(x))
}

/// Elliptic nose over the first quarter (from a third of the height), then the tapered tail.
fn streamlined_body(x: f32, _y: f32) -> Sample {
    let t = 1.0 - frac(x, 0.0, 0.25 * BODY_LENGTH);
    let nose = (1.0 - t * t).sqrt().max(1.0 / 3.0);
    body_sample(nose.min(tail_profile(x)))
}

pub(super) fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

/// Smooth 0 → 1 ramp over `t` in [0, 1].
pub(super) fn ease(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Fraction of the way from `a` to `b`.
pub(super) fn frac(x: f32, a: f32, b: f32) -> f32 {
    ((x - a) / (b - a)).clamp(0.0, 1.0)
}

/// Top of a tyre standing on the floor, seen from above: centre `xc`, radius `r`, occupying
/// `y_in..=y_out` across the car.
pub(super) fn wheel(x: f32, y: f32, xc: f32, r: f32, y_in: f32, y_out: f32) -> f32 {
    let dx = x - xc;
    if y < y_in || y > y_out || dx.abs() > r {
        return 0.0;
    }
    r + (r * r - dx * dx).max(0.0).sqrt()
}

/// A fender crown over a wheel at `xc`: `base` far from it, `crown` above it.
pub(super) fn fender(x: f32, xc: f32, half_len: f32, base: f32, crown: f32) -> f32 {
    let t = ((x - xc) / half_len).abs();
    if t >= 1.0 {
        base
    } else {
        lerp(base, crown, 0.5 + 0.5 * (std::f32::consts::PI * t).cos())
    }
}

/// Open-wheel single-seater: front wing, nose, exposed wheels, cockpit with roll hoop,
/// sidepods, engine cover, diffuser and rear wing. 5.6 m × 2.0 m × 0.95 m.
fn f1(x: f32, y: f32) -> Sample {
    let mut body = 0.0f32;
    // Front wing with endplates.
    if x <= 0.45 && y <= 0.95 {
        body = body.max(if y >= 0.86 {
            0.30
        } else {
            0.10 + 0.08 * x / 0.45
        });
    }
    // Nose cone, widening and rising to the monocoque.
    if x <= 1.8 {
        let t = x / 1.8;
        if y <= 0.07 + 0.21 * t {
            body = body.max(0.22 + 0.36 * t.sqrt());
        }
    }
    // Floor / plank.
    if (1.8..=4.9).contains(&x) && y <= 0.70 {
        body = body.max(0.06);
    }
    // Monocoque with the cockpit opening, then the roll hoop / airbox.
    if (1.8..=3.1).contains(&x) && y <= 0.30 {
        let cockpit = (2.05..=2.75).contains(&x) && y <= 0.20;
        body = body.max(if cockpit { 0.42 } else { 0.62 });
    }
    if (2.75..=3.1).contains(&x) && y <= 0.17 {
        body = body.max(0.95);
    }
    // Sidepods with a coke-bottle taper towards the rear.
    if (2.2..=4.3).contains(&x) {
        let half = lerp(0.56, 0.30, frac(x, 3.5, 4.3));
        if y <= half {
            body = body.max(lerp(0.50, 0.34, frac(x, 2.8, 4.3)));
        }
    }
    // Engine cover falling from the airbox to the gearbox.
    if (3.1..=4.9).contains(&x) {
        let t = frac(x, 3.1, 4.9);
        if y <= 0.24 - 0.10 * t {
            body = body.max(0.92 - 0.42 * t);
        }
    }
    // Diffuser and gearbox, then the rear wing with its endplates.
    if (4.9..=5.2).contains(&x) && y <= 0.50 {
        body = body.max(0.30);
    }
    if x >= 5.2 && y <= 0.52 {
        body = body.max(if x >= 5.3 { 0.95 } else { 0.55 });
    }
    let wheel_height = wheel(x, y, 0.95, 0.33, 0.64, 1.0).max(wheel(x, y, 4.55, 0.36, 0.60, 1.0));
    Sample {
        body,
        wheel: wheel_height,
    }
}

/// Long-hood retro grand tourer: upright grille, long crowned hood, flowing fenders over
/// running boards, a set-back narrow greenhouse and a fastback tail. 5.5 m × 2.1 m × 1.3 m.
fn duesen_bayern(x: f32, y: f32) -> Sample {
    let (front, rear) = (0.98, 4.40);
    let wheels = wheel(x, y, front, 0.39, 0.74, 1.02).max(wheel(x, y, rear, 0.40, 0.72, 1.02));
    // Fenders reach the full width around the wheels.
    let near_front = (x - front).abs() <= 0.65;
    let near_rear = (x - rear).abs() <= 0.70;
    let mut body = 0.0f32;
    if (near_front || near_rear) && y <= 1.05 && y > 0.70 {
        body = if near_front {
            fender(x, front, 0.65, 0.60, 1.02)
        } else {
            fender(x, rear, 0.70, 0.60, 1.05)
        };
    }
    // Running boards between the fenders.
    if (front + 0.65..=rear - 0.70).contains(&x) && (0.82..=1.0).contains(&y) {
        body = body.max(0.42);
    }
    // Main body: rounded nose, parallel sides, tapering tail.
    let half = if x < 0.45 {
        lerp(0.55, 0.82, ease(x / 0.45))
    } else {
        lerp(0.82, 0.62, ease(frac(x, 4.9, 5.5)))
    };
    if y <= half {
        let crown = 1.0 - 0.10 * (y / half).powi(2);
        let centre = if x < 0.25 {
            0.78 // upright grille
        } else if x < 2.7 {
            lerp(0.90, 0.97, frac(x, 0.25, 2.7)) * crown
        } else {
            // Beltline behind the hood; the greenhouse stands on it.
            lerp(0.97, 0.80, ease(frac(x, 4.0, 5.5))) * crown
        };
        body = body.max(centre);
        let glass_half = lerp(0.68, 0.45, frac(x, 3.6, 5.0));
        if (2.7..=5.3).contains(&x) && y <= glass_half {
            let roof = if x < 3.15 {
                lerp(0.97, 1.30, ease(frac(x, 2.7, 3.15)))
            } else if x < 3.9 {
                1.30
            } else {
                lerp(1.30, 0.85, ease(frac(x, 3.9, 5.3)))
            };
            body = body.max(roof * (1.0 - 0.06 * (y / glass_half).powi(2)));
        }
    }
    Sample {
        body,
        wheel: wheels,
    }
}

/// Mid-engine sports car: short low nose, steep windshield, cab-forward cabin, side intakes,
/// long engine cover with a rear spoiler, wide haunches. 4.63 m × 1.93 m × 1.23 m.
fn corvette_c8(x: f32, y: f32) -> Sample {
    let (front, rear) = (0.98, 3.70);
    let wheels = wheel(x, y, front, 0.34, 0.70, 0.95).max(wheel(x, y, rear, 0.36, 0.68, 0.96));
    let half = if x < 0.40 {
        lerp(0.74, 0.94, ease(x / 0.40))
    } else if x < 4.35 {
        lerp(0.94, 0.965, frac(x, 2.6, 3.4))
    } else {
        lerp(0.965, 0.86, frac(x, 4.35, 4.63))
    };
    let mut body = 0.0f32;
    if y <= half {
        let edge = frac(y / half, 0.72, 1.0);
        let rounding = 1.0 - 0.30 * edge * edge;
        // Shoulder line with fender crowns over the wheels.
        let shoulder = fender(x, front, 0.55, lerp(0.74, 0.92, frac(x, 1.5, 3.0)), 0.84)
            .max(fender(x, rear, 0.60, 0.0, 0.98));
        let centre = if x < 1.15 {
            0.46 + 0.38 * (x / 1.15).powf(0.8)
        } else if x < 1.80 {
            lerp(0.84, 1.23, ease(frac(x, 1.15, 1.80)))
        } else if x < 2.45 {
            1.23
        } else if x >= 4.42 {
            1.06 // spoiler lip
        } else {
            1.00
        };
        let top = if (1.15..2.45).contains(&x) {
            // Nose, windshield and roof over the cabin.
            if y <= 0.64 {
                centre
            } else {
                shoulder
            }
        } else if (2.45..4.1).contains(&x) {
            // Engine cover between the two flying buttresses behind the cabin.
            if y <= 0.50 {
                lerp(1.04, 0.95, frac(x, 2.45, 4.1))
            } else if y <= 0.72 && x < 3.5 {
                lerp(1.15, 0.96, frac(x, 2.45, 3.5))
            } else {
                shoulder
            }
        } else if y <= 0.72 {
            centre
        } else {
            shoulder
        };
        body = top.max(shoulder.min(centre)) * rounding;
        // Side air intakes ahead of the rear wheels.
        if (2.45..=3.05).contains(&x) && y >= 0.80 {
            body = body.min(0.58);
        }
    }
    Sample {
        body,
        wheel: wheels,
    }
}
