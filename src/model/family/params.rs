//! The family's parameters, their units and each kind's range.

use super::Kind;

/// One parameter of a generated car. Lengths and heights are in metres, angles in degrees
/// from the horizontal, fractions between 0 and 1.
///
/// Heights are above the floor pan: a height map cannot hold the gap under a car, so every
/// column is solid down to the floor and the ride height shows as the whole body standing
/// that much taller (see [`Param::RideHeight`]). Each kind samples a parameter uniformly
/// within its range ([`Kind::range`]; the module documentation has the table); a parameter a
/// kind does not use has no range there.
///
/// The order of the variants is part of the family's definition: every seed draws one
/// random number per parameter in this order, so reordering them would change every car.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Param {
    /// Nose to tail, m.
    Length,
    /// Overall width, m.
    Width,
    /// Floor clearance, m. The map fills the gap under the body, so it adds to every body
    /// column's height; the tyres' tops (two radii above the floor) do not move with it.
    RideHeight,
    /// Tyre radius, m. Tyres are columns two radii tall at the four corners, fixed (not
    /// editable) where they stand above the bodywork, as an open-wheeler's do.
    WheelRadius,
    /// Nose to the front axle, m.
    FrontOverhang,
    /// Rear axle to the tail, m.
    RearOverhang,
    /// Length over which the nose rises from its leading edge to the bonnet, m (racers: the
    /// nose cone up to the monocoque).
    NoseLength,
    /// Height of the nose's leading edge above the floor pan, m.
    NoseHeight,
    /// Shape of the nose, 0 to 1: 0 a straight wedge and a rounded plan, 1 a face that rises
    /// at once and a nearly square plan.
    NoseBluntness,
    /// Bonnet and shoulder (beltline) height above the floor pan at the windscreen, m; the
    /// beltline rises to the deck height towards the tail (racers: the sidepods' height).
    BeltHeight,
    /// Where the windscreen's base is, as a fraction of the length from the nose (racers:
    /// the cockpit opening's front).
    CabinPosition,
    /// Length of the flat roof, m (racers: of the cockpit opening). For closed cars it is
    /// what the length leaves between windscreen and backlight; seeds whose cabin length
    /// falls outside the range are drawn again.
    CabinLength,
    /// Roof height above the floor pan, m (racers: the roll hoop and airbox).
    RoofHeight,
    /// Windscreen angle from the horizontal, degrees.
    WindscreenSlope,
    /// Backlight (rear window, hatch or cab back) angle from the horizontal, degrees.
    BacklightSlope,
    /// Greenhouse width as a fraction of the body's width (tumblehome).
    GreenhouseWidth,
    /// Deck behind the backlight, m: a saloon's boot, a sports car's rear deck, a pickup's
    /// bed, the lip under a hatch or an estate's or van's rear doors.
    DeckLength,
    /// Height of that deck above the floor pan, m (pickups: the bed floor, whose walls stand
    /// at the beltline).
    DeckHeight,
    /// Last part of the car over which it narrows and falls to its cut-off, m (racers: the
    /// engine cover from the airbox down to the gearbox).
    TailLength,
    /// Boat tail: the fraction of the half width lost over the tail (racers: of the
    /// sidepods', the coke-bottle shape).
    TailTaper,
    /// Kamm cut-off: the fraction of the height at the tail's start that is left at its end.
    TailCutoff,
    /// Front wing height above the floor pan, m (racers only). A wing is a solid block down
    /// to the floor in the map, as everything is.
    FrontWingHeight,
    /// Front wing chord, m, from the nose back (racers only).
    FrontWingChord,
    /// Rear wing height above the floor pan, m (racers only).
    RearWingHeight,
    /// Rear wing chord, m, forward from the tail (racers only).
    RearWingChord,
}

/// How many parameters there are.
pub const PARAM_COUNT: usize = 25;

impl Param {
    /// Every parameter, in the order seeds draw them.
    pub const ALL: [Param; PARAM_COUNT] = [
        Param::Length,
        Param::Width,
        Param::RideHeight,
        Param::WheelRadius,
        Param::FrontOverhang,
        Param::RearOverhang,
        Param::NoseLength,
        Param::NoseHeight,
        Param::NoseBluntness,
        Param::BeltHeight,
        Param::CabinPosition,
        Param::CabinLength,
        Param::RoofHeight,
        Param::WindscreenSlope,
        Param::BacklightSlope,
        Param::GreenhouseWidth,
        Param::DeckLength,
        Param::DeckHeight,
        Param::TailLength,
        Param::TailTaper,
        Param::TailCutoff,
        Param::FrontWingHeight,
        Param::FrontWingChord,
        Param::RearWingHeight,
        Param::RearWingChord,
    ];

    /// The parameter's name on the command line and in JSON, e.g. `roof-height`.
    pub fn name(self) -> &'static str {
        match self {
            Param::Length => "length",
            Param::Width => "width",
            Param::RideHeight => "ride-height",
            Param::WheelRadius => "wheel-radius",
            Param::FrontOverhang => "front-overhang",
            Param::RearOverhang => "rear-overhang",
            Param::NoseLength => "nose-length",
            Param::NoseHeight => "nose-height",
            Param::NoseBluntness => "nose-bluntness",
            Param::BeltHeight => "belt-height",
            Param::CabinPosition => "cabin-position",
            Param::CabinLength => "cabin-length",
            Param::RoofHeight => "roof-height",
            Param::WindscreenSlope => "windscreen-slope",
            Param::BacklightSlope => "backlight-slope",
            Param::GreenhouseWidth => "greenhouse-width",
            Param::DeckLength => "deck-length",
            Param::DeckHeight => "deck-height",
            Param::TailLength => "tail-length",
            Param::TailTaper => "tail-taper",
            Param::TailCutoff => "tail-cutoff",
            Param::FrontWingHeight => "front-wing-height",
            Param::FrontWingChord => "front-wing-chord",
            Param::RearWingHeight => "rear-wing-height",
            Param::RearWingChord => "rear-wing-chord",
        }
    }

    /// The unit of the parameter's value: `m`, `deg` or `fraction`.
    pub fn unit(self) -> &'static str {
        match self {
            Param::WindscreenSlope | Param::BacklightSlope => "deg",
            Param::NoseBluntness
            | Param::CabinPosition
            | Param::GreenhouseWidth
            | Param::TailTaper
            | Param::TailCutoff => "fraction",
            _ => "m",
        }
    }

    /// The parameter named `name` (as [`Param::name`] spells it); the error lists them all.
    pub fn from_name(name: &str) -> crate::Result<Param> {
        Param::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Param::ALL.iter().map(|p| p.name()).collect();
                crate::Error::invalid(format!(
                    "unknown car parameter {name:?}; parameters: {}",
                    names.join(", ")
                ))
            })
    }
}

/// `(low, high)`, or `None` where the kind does not use the parameter.
type Ranges = [Option<(f32, f32)>; PARAM_COUNT];

const fn r(low: f32, high: f32) -> Option<(f32, f32)> {
    Some((low, high))
}
const NA: Option<(f32, f32)> = None;

/// Ranges in the order of [`Param::ALL`].
const RACER: Ranges = [
    r(4.6, 5.6),   // length
    r(1.8, 2.0),   // width
    r(0.03, 0.06), // ride height
    r(0.32, 0.36), // wheel radius
    r(0.85, 1.1),  // front overhang
    r(0.55, 0.85), // rear overhang
    r(1.2, 1.8),   // nose length
    r(0.12, 0.3),  // nose height
    r(0.0, 1.0),   // nose bluntness
    r(0.38, 0.52), // belt (sidepods)
    r(0.33, 0.42), // cabin position (cockpit)
    r(0.55, 0.8),  // cabin length (cockpit)
    r(0.8, 0.95),  // roof (airbox)
    NA,            // windscreen slope
    NA,            // backlight slope
    NA,            // greenhouse width
    NA,            // deck length
    NA,            // deck height
    r(1.0, 1.8),   // tail length (engine cover)
    r(0.3, 0.6),   // tail taper (sidepods)
    r(0.3, 0.5),   // tail cut-off (gearbox)
    r(0.08, 0.22), // front wing height
    r(0.3, 0.55),  // front wing chord
    r(0.8, 0.95),  // rear wing height
    r(0.25, 0.45), // rear wing chord
];

const HATCHBACK: Ranges = [
    r(3.6, 4.3),
    r(1.65, 1.85),
    r(0.12, 0.17),
    r(0.29, 0.33),
    r(0.65, 0.9),
    r(0.5, 0.75),
    r(0.5, 0.9),
    r(0.35, 0.55),
    r(0.3, 0.8),
    r(0.7, 0.84),
    r(0.26, 0.33),
    r(0.8, 1.8),
    r(1.26, 1.38),
    r(25.0, 35.0),
    r(45.0, 75.0),
    r(0.78, 0.88),
    r(0.05, 0.25),
    r(0.82, 0.95),
    r(0.05, 0.2),
    r(0.0, 0.1),
    r(0.9, 1.0),
    NA,
    NA,
    NA,
    NA,
];

const SALOON: Ranges = [
    r(4.5, 5.1),
    r(1.75, 1.9),
    r(0.12, 0.16),
    r(0.31, 0.35),
    r(0.8, 1.0),
    r(0.9, 1.2),
    r(0.6, 1.0),
    r(0.35, 0.55),
    r(0.2, 0.7),
    r(0.72, 0.84),
    r(0.28, 0.34),
    r(0.8, 1.6),
    r(1.17, 1.28),
    r(26.0, 36.0),
    r(24.0, 40.0),
    r(0.76, 0.86),
    r(0.6, 1.0),
    r(0.8, 0.9),
    r(0.2, 0.45),
    r(0.03, 0.12),
    r(0.8, 0.95),
    NA,
    NA,
    NA,
    NA,
];

const ESTATE: Ranges = [
    r(4.4, 5.0),
    r(1.75, 1.9),
    r(0.12, 0.17),
    r(0.31, 0.35),
    r(0.8, 1.0),
    r(0.9, 1.2),
    r(0.6, 1.0),
    r(0.35, 0.55),
    r(0.2, 0.7),
    r(0.72, 0.85),
    r(0.28, 0.34),
    r(1.4, 2.6),
    r(1.25, 1.4),
    r(24.0, 34.0),
    r(65.0, 85.0),
    r(0.78, 0.88),
    r(0.05, 0.2),
    r(0.85, 1.0),
    r(0.05, 0.2),
    r(0.0, 0.08),
    r(0.9, 1.0),
    NA,
    NA,
    NA,
    NA,
];

const VAN: Ranges = [
    r(4.6, 5.6),
    r(1.85, 2.05),
    r(0.16, 0.22),
    r(0.32, 0.37),
    r(0.75, 1.0),
    r(0.8, 1.2),
    r(0.4, 0.8),
    r(0.55, 0.8),
    r(0.5, 1.0),
    r(0.85, 1.05),
    r(0.1, 0.18),
    r(2.0, 4.0),
    r(1.75, 2.3),
    r(30.0, 45.0),
    r(82.0, 89.0),
    r(0.9, 0.96),
    r(0.0, 0.1),
    r(0.85, 1.05),
    r(0.02, 0.1),
    r(0.0, 0.03),
    r(0.95, 1.0),
    NA,
    NA,
    NA,
    NA,
];

const SPORTS_CAR: Ranges = [
    r(4.2, 4.7),
    r(1.85, 2.0),
    r(0.09, 0.13),
    r(0.32, 0.36),
    r(0.85, 1.1),
    r(0.8, 1.1),
    r(0.9, 1.4),
    r(0.25, 0.4),
    r(0.0, 0.4),
    r(0.56, 0.68),
    r(0.3, 0.4),
    r(0.3, 1.0),
    r(0.96, 1.08),
    r(20.0, 28.0),
    r(15.0, 28.0),
    r(0.68, 0.8),
    r(0.2, 0.6),
    r(0.7, 0.82),
    r(0.3, 0.7),
    r(0.05, 0.2),
    r(0.7, 0.9),
    NA,
    NA,
    NA,
    NA,
];

const PICKUP: Ranges = [
    r(4.9, 5.9),
    r(1.85, 2.05),
    r(0.2, 0.28),
    r(0.36, 0.42),
    r(0.85, 1.1),
    r(1.0, 1.4),
    r(0.4, 0.8),
    r(0.65, 0.9),
    r(0.6, 1.0),
    r(0.85, 1.05),
    r(0.22, 0.3),
    r(0.8, 1.6),
    r(1.5, 1.75),
    r(28.0, 40.0),
    r(80.0, 88.0),
    r(0.82, 0.92),
    r(1.5, 2.4),
    r(0.35, 0.55),
    r(0.02, 0.1),
    r(0.0, 0.03),
    r(0.95, 1.0),
    NA,
    NA,
    NA,
    NA,
];

/// The kind's range of `param`, `(low, high)` in the parameter's unit, or `None` when the
/// kind does not use it.
pub(super) fn range(kind: Kind, param: Param) -> Option<(f32, f32)> {
    let table = match kind {
        Kind::Racer => &RACER,
        Kind::Hatchback => &HATCHBACK,
        Kind::Saloon => &SALOON,
        Kind::Estate => &ESTATE,
        Kind::Van => &VAN,
        Kind::SportsCar => &SPORTS_CAR,
        Kind::Pickup => &PICKUP,
    };
    table[param as usize]
}
