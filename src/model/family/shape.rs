//! Plan-view shape functions of the generated kinds: for a point `x` metres behind the nose and
//! `y` metres off the centre line, the heights of the bodywork and of the tyres there.

use super::params::Param;
use super::{CarParams, Kind};
use crate::model::preset::{ease, frac, lerp, wheel, Sample};

/// Thinnest a pickup bed's walls and tailgate are, m (at least one column on coarse grids).
const BED_WALL: f32 = 0.08;
/// Length of a racer's roll hoop and airbox behind the cockpit, m.
const AIRBOX: f32 = 0.35;
/// Shortest gearbox between a racer's engine cover and its rear wing, m.
const GEARBOX: f32 = 0.1;

/// A car's parameters with every value a kind uses (0 where it does not).
struct Values<'a>(&'a CarParams);

impl Values<'_> {
    fn get(&self, param: Param) -> f32 {
        self.0.get(param).unwrap_or(0.0)
    }
}

/// Where a closed car's glass meets the roof: `(windscreen top, roof end)`, m from the nose.
fn cabin_span(p: &Values) -> (f32, f32) {
    let length = p.get(Param::Length);
    let roof = p.get(Param::RoofHeight);
    let belt = p.get(Param::BeltHeight);
    let windscreen_base = p.get(Param::CabinPosition) * length;
    let windscreen_top =
        windscreen_base + (roof - belt) / p.get(Param::WindscreenSlope).to_radians().tan();
    let backlight_end = length - p.get(Param::DeckLength);
    let backlight_foot = backlight_foot(p);
    let roof_end =
        backlight_end - (roof - backlight_foot) / p.get(Param::BacklightSlope).to_radians().tan();
    (windscreen_top, roof_end)
}

/// Height the backlight falls to, above the floor pan: the deck, or for a pickup the beltline
/// (its cab's back wall, in front of the bed).
fn backlight_foot(p: &Values) -> f32 {
    if p.0.kind() == Kind::Pickup {
        p.get(Param::BeltHeight)
    } else {
        p.get(Param::DeckHeight)
    }
}

/// A closed car's flat roof length, m: what the length leaves between the windscreen and the
/// backlight (negative when they would cross).
pub(super) fn closed_cabin_length(params: &CarParams) -> f32 {
    let (top, end) = cabin_span(&Values(params));
    end - top
}

/// Whether a racer's parts follow each other along the car: the nose cone ends before the
/// cockpit, the engine cover and a gearbox fit before the rear wing, and the front wing is
/// ahead of the front tyres.
pub(super) fn racer_fits(params: &CarParams) -> bool {
    let p = Values(params);
    let length = p.get(Param::Length);
    let cockpit = p.get(Param::CabinPosition) * length;
    let cover_end = cockpit + p.get(Param::CabinLength) + AIRBOX + p.get(Param::TailLength);
    p.get(Param::NoseLength) + 0.1 <= cockpit
        && cover_end + GEARBOX <= length - p.get(Param::RearWingChord)
        && p.get(Param::FrontWingChord) + 0.05
            <= p.get(Param::FrontOverhang) - p.get(Param::WheelRadius)
}

/// Tallest point of the car, m (the voxelisation's cap).
pub(super) fn top(params: &CarParams) -> f32 {
    let p = Values(params);
    let parts = [
        Param::RoofHeight,
        Param::RearWingHeight,
        Param::BeltHeight,
        Param::DeckHeight,
        Param::NoseHeight,
    ];
    let body = parts.iter().map(|&q| p.get(q)).fold(0.0f32, f32::max);
    // Racers' monocoque and endplates, sports cars' fender crowns stand a little above.
    (p.get(Param::RideHeight) + body + 0.15).max(2.0 * p.get(Param::WheelRadius))
}

/// The shape function of `params` on a grid of column width `dx` (m).
pub(super) fn shape(params: &CarParams, dx: f32) -> Box<dyn Fn(f32, f32) -> Sample + '_> {
    if params.kind() == Kind::Racer {
        Box::new(move |x, y| racer(&Values(params), x, y))
    } else {
        Box::new(move |x, y| closed(&Values(params), dx, x, y))
    }
}

/// Tops of the four tyres: centres at the axles, `tyre_width` wide, outer face `y_out` from
/// the centre line.
fn tyres(p: &Values, x: f32, y: f32, tyre_width: (f32, f32), y_out: f32) -> f32 {
    let r = p.get(Param::WheelRadius);
    let front = p.get(Param::FrontOverhang);
    let rear = p.get(Param::Length) - p.get(Param::RearOverhang);
    wheel(x, y, front, r, y_out - tyre_width.0, y_out).max(wheel(
        x,
        y,
        rear,
        r,
        y_out - tyre_width.1,
        y_out,
    ))
}

/// Hatchbacks, saloons, estates, vans, sports cars and pickups: a nose rising to the bonnet,
/// a beltline rising towards the tail, a greenhouse of three planes (windscreen, roof,
/// backlight) that is narrower than the body, a deck behind it, and a tail that narrows and
/// falls to its cut-off.
fn closed(p: &Values, dx: f32, x: f32, y: f32) -> Sample {
    let kind = p.0.kind();
    let length = p.get(Param::Length);
    let half = 0.5 * p.get(Param::Width);
    let blunt = p.get(Param::NoseBluntness);
    let nose_length = p.get(Param::NoseLength);
    let tail_start = length - p.get(Param::TailLength);
    let tail = ease(frac(x, tail_start, length));

    // Plan: an elliptic nose whose tip keeps more of the width the blunter it is, a boat tail.
    let tip = 0.6 + 0.35 * blunt;
    let t_nose = frac(x, 0.0, nose_length);
    let nose_plan = tip + (1.0 - tip) * (1.0 - (1.0 - t_nose) * (1.0 - t_nose)).sqrt();
    let half_width = half * nose_plan * lerp(1.0, 1.0 - p.get(Param::TailTaper), tail);
    let wheels = tyres(p, x, y, (0.12 * 2.0 * half, 0.12 * 2.0 * half), half - 0.03);
    if y > half_width {
        return Sample {
            body: 0.0,
            wheel: wheels,
        };
    }

    let belt = p.get(Param::BeltHeight);
    let deck = p.get(Param::DeckHeight);
    let roof = p.get(Param::RoofHeight);
    let windscreen_base = p.get(Param::CabinPosition) * length;
    let backlight_end = length - p.get(Param::DeckLength);
    // Lower body: the nose's face (steeper the blunter), then a beltline rising to the deck.
    let mut z = if x < nose_length {
        let nose = p.get(Param::NoseHeight);
        let rise = 1.0 - (1.0 - t_nose).powf(1.0 + 4.0 * blunt);
        lerp(nose, belt, rise)
    } else if kind == Kind::Pickup {
        belt
    } else {
        lerp(belt, deck, frac(x, windscreen_base, backlight_end))
    };
    let greenhouse_half = p.get(Param::GreenhouseWidth) * half_width;
    if kind == Kind::SportsCar && y > greenhouse_half {
        // Fender crowns over the wheels.
        let crown =
            |xc: f32| 0.5 + 0.5 * (std::f32::consts::PI * frac((x - xc).abs(), 0.0, 0.7)).cos();
        let front = p.get(Param::FrontOverhang);
        let rear = length - p.get(Param::RearOverhang);
        z += 0.08 * crown(front).max(crown(rear));
    }
    if (windscreen_base..backlight_end).contains(&x) && y <= greenhouse_half {
        let windscreen =
            belt + (x - windscreen_base) * p.get(Param::WindscreenSlope).to_radians().tan();
        let backlight = backlight_foot(p)
            + (backlight_end - x) * p.get(Param::BacklightSlope).to_radians().tan();
        let crown = 1.0 - 0.04 * (y / greenhouse_half).powi(2);
        z = z.max(roof.min(windscreen).min(backlight) * crown);
    }
    if kind == Kind::Pickup && x >= backlight_end {
        // The bed: a floor between square walls at the beltline and a tailgate.
        let wall = BED_WALL.max(1.01 * dx);
        z = if y > half_width - wall || x > length - wall {
            belt
        } else {
            deck
        };
    } else {
        // Rounded shoulders: the outermost tenth of the half width falls away.
        z *= 1.0 - 0.15 * (y / half_width).powi(8);
    }
    z *= lerp(1.0, p.get(Param::TailCutoff), tail);
    Sample {
        body: p.get(Param::RideHeight) + z,
        wheel: wheels,
    }
}

/// Open-wheel racer: front wing with endplates, nose cone, monocoque with the cockpit
/// opening, roll hoop and airbox, sidepods narrowing to the rear, engine cover falling to the
/// gearbox, rear wing, floor, and exposed tyres.
fn racer(p: &Values, x: f32, y: f32) -> Sample {
    let length = p.get(Param::Length);
    let width = p.get(Param::Width);
    let half = 0.5 * width;
    let blunt = p.get(Param::NoseBluntness);
    let belt = p.get(Param::BeltHeight);
    let roof = p.get(Param::RoofHeight);
    let monocoque = belt + 0.12;
    let nose_length = p.get(Param::NoseLength);
    let cockpit = p.get(Param::CabinPosition) * length;
    let cockpit_end = cockpit + p.get(Param::CabinLength);
    let airbox_end = cockpit_end + AIRBOX;
    let cover_end = airbox_end + p.get(Param::TailLength);
    let rear_wing = length - p.get(Param::RearWingChord);

    let mut z = 0.0f32;
    // Front wing with endplates, ahead of the front tyres.
    if x <= p.get(Param::FrontWingChord) && y <= half - 0.02 {
        let wing = p.get(Param::FrontWingHeight);
        z = z.max(if y >= half - 0.1 { wing + 0.12 } else { wing });
    }
    // Nose cone: wider and fuller the blunter.
    if x <= nose_length {
        let t = x / nose_length;
        let cone_half = width * (0.035 + 0.02 * blunt + 0.11 * t);
        if y <= cone_half {
            let nose = p.get(Param::NoseHeight);
            z = z.max(lerp(nose, monocoque, t.powf(1.0 / (1.0 + 2.0 * blunt))));
        }
    }
    // Floor between the axles' reach.
    if (nose_length..=rear_wing).contains(&x) && y <= 0.36 * width {
        z = z.max(0.03);
    }
    // Monocoque with the cockpit opening, then the roll hoop and airbox.
    if (nose_length..=airbox_end).contains(&x) && y <= 0.15 * width {
        let opening = (cockpit..=cockpit_end).contains(&x) && y <= 0.1 * width;
        z = z.max(if opening { monocoque - 0.22 } else { monocoque });
    }
    if (cockpit_end..=airbox_end).contains(&x) && y <= 0.085 * width {
        z = z.max(roof);
    }
    // Sidepods narrowing (coke bottle) and falling along the engine cover.
    let t_cover = frac(x, airbox_end, cover_end);
    if (cockpit + 0.15..=cover_end).contains(&x) {
        let pod_half = 0.28 * width * lerp(1.0, 1.0 - p.get(Param::TailTaper), t_cover);
        if y <= pod_half {
            z = z.max(lerp(belt, 0.7 * belt, t_cover));
        }
    }
    // Engine cover from the airbox down to the gearbox, then the gearbox.
    if (airbox_end..=cover_end).contains(&x) && y <= width * lerp(0.12, 0.07, t_cover) {
        z = z.max(roof * lerp(0.97, p.get(Param::TailCutoff), t_cover));
    }
    if (cover_end..=rear_wing).contains(&x) && y <= 0.2 * width {
        z = z.max(roof * p.get(Param::TailCutoff));
    }
    // Rear wing across the middle half of the width.
    if x >= rear_wing && y <= 0.26 * width {
        z = z.max(p.get(Param::RearWingHeight));
    }
    let wheels = tyres(p, x, y, (0.3, 0.38), half);
    Sample {
        body: if z > 0.0 {
            p.get(Param::RideHeight) + z
        } else {
            0.0
        },
        wheel: wheels,
    }
}
