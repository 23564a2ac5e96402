//! A procedural family of voxel cars to learn from: open-wheel racers with wings,
//! hatchbacks, saloons, estates, vans, sports cars and pickups, each drawn from a seed.
//!
//! A seed picks a kind among those a [`Family`] selects (all by default) and then one value of
//! each of the kind's parameters ([`Param`]), uniformly within its range: the table below, or
//! a narrower range the family sets. Closed cars must leave a flat roof whose length
//! ([`Param::CabinLength`]) lies within its range, and a racer's parts must follow each other
//! along the car; a seed whose first draw does not is drawn again from its own stream, so
//! every car is a pure function of its seed and its family, on any platform and thread count.
//! The car is then sampled on a grid of `nx` columns along its length as the presets are: one
//! empty column of margin at each end and side, the voxel size set by the length, heights in
//! whole voxels, tyres fixed where they stand above the bodywork.
//!
//! A height map has no overhangs: every column is solid from the floor up. The gap under the
//! car, the wheel arches and the space under the wings cannot be represented; the ride height
//! raises the body, the tyres are columns two radii tall, and a wing is a block down to the
//! floor.
//!
//! **Training and held-out seeds are disjoint by construction**: a seed whose last decimal
//! digit is 9 is held out ([`Split::of`]), every other seed is for training, and
//! [`Split::seeds`] lists each split's seeds in order. The built-in presets
//! ([`PRESETS`](super::PRESETS)) are
//! built by hand, not from a seed, and are in neither split.
//!
//! ```
//! use aero::model::family::{Family, Kind, Param, Split};
//! use aero::model::VoxelModel;
//!
//! let family = Family::of(&[Kind::Hatchback, Kind::Van])?.narrow(Param::Length, 4.0, 4.8)?;
//! let seed = Split::Training.seeds().nth(3).unwrap();
//! let car = VoxelModel::generate(seed, &family, 64)?;
//! assert_eq!(car.nx(), 64);
//! let params = family.sample(seed)?;
//! assert!([Kind::Hatchback, Kind::Van].contains(&params.kind()));
//! assert!((4.0..=4.8).contains(&params.get(Param::Length).unwrap()));
//! assert_eq!(params.build(64)?, car); // the same seed gives the same car
//! assert_eq!(Split::of(seed), Split::Training);
//! # Ok::<(), aero::Error>(())
//! ```
//!
//! The ranges (lengths and heights in m, heights above the floor pan, angles in degrees from
//! the horizontal; "–" where a kind does not use the parameter):
//!
//! | parameter | racer | hatchback | saloon | estate | van | sports-car | pickup |
//! |---|---|---|---|---|---|---|---|
//! | length (m) | 4.6–5.6 | 3.6–4.3 | 4.5–5.1 | 4.4–5 | 4.6–5.6 | 4.2–4.7 | 4.9–5.9 |
//! | width (m) | 1.8–2 | 1.65–1.85 | 1.75–1.9 | 1.75–1.9 | 1.85–2.05 | 1.85–2 | 1.85–2.05 |
//! | ride-height (m) | 0.03–0.06 | 0.12–0.17 | 0.12–0.16 | 0.12–0.17 | 0.16–0.22 | 0.09–0.13 | 0.2–0.28 |
//! | wheel-radius (m) | 0.32–0.36 | 0.29–0.33 | 0.31–0.35 | 0.31–0.35 | 0.32–0.37 | 0.32–0.36 | 0.36–0.42 |
//! | front-overhang (m) | 0.85–1.1 | 0.65–0.9 | 0.8–1 | 0.8–1 | 0.75–1 | 0.85–1.1 | 0.85–1.1 |
//! | rear-overhang (m) | 0.55–0.85 | 0.5–0.75 | 0.9–1.2 | 0.9–1.2 | 0.8–1.2 | 0.8–1.1 | 1–1.4 |
//! | nose-length (m) | 1.2–1.8 | 0.5–0.9 | 0.6–1 | 0.6–1 | 0.4–0.8 | 0.9–1.4 | 0.4–0.8 |
//! | nose-height (m) | 0.12–0.3 | 0.35–0.55 | 0.35–0.55 | 0.35–0.55 | 0.55–0.8 | 0.25–0.4 | 0.65–0.9 |
//! | nose-bluntness (fraction) | 0–1 | 0.3–0.8 | 0.2–0.7 | 0.2–0.7 | 0.5–1 | 0–0.4 | 0.6–1 |
//! | belt-height (m) | 0.38–0.52 | 0.7–0.84 | 0.72–0.84 | 0.72–0.85 | 0.85–1.05 | 0.56–0.68 | 0.85–1.05 |
//! | cabin-position (fraction) | 0.33–0.42 | 0.26–0.33 | 0.28–0.34 | 0.28–0.34 | 0.1–0.18 | 0.3–0.4 | 0.22–0.3 |
//! | cabin-length (m) | 0.55–0.8 | 0.8–1.8 | 0.8–1.6 | 1.4–2.6 | 2–4 | 0.3–1 | 0.8–1.6 |
//! | roof-height (m) | 0.8–0.95 | 1.26–1.38 | 1.17–1.28 | 1.25–1.4 | 1.75–2.3 | 0.96–1.08 | 1.5–1.75 |
//! | windscreen-slope (deg) | – | 25–35 | 26–36 | 24–34 | 30–45 | 20–28 | 28–40 |
//! | backlight-slope (deg) | – | 45–75 | 24–40 | 65–85 | 82–89 | 15–28 | 80–88 |
//! | greenhouse-width (fraction) | – | 0.78–0.88 | 0.76–0.86 | 0.78–0.88 | 0.9–0.96 | 0.68–0.8 | 0.82–0.92 |
//! | deck-length (m) | – | 0.05–0.25 | 0.6–1 | 0.05–0.2 | 0–0.1 | 0.2–0.6 | 1.5–2.4 |
//! | deck-height (m) | – | 0.82–0.95 | 0.8–0.9 | 0.85–1 | 0.85–1.05 | 0.7–0.82 | 0.35–0.55 |
//! | tail-length (m) | 1–1.8 | 0.05–0.2 | 0.2–0.45 | 0.05–0.2 | 0.02–0.1 | 0.3–0.7 | 0.02–0.1 |
//! | tail-taper (fraction) | 0.3–0.6 | 0–0.1 | 0.03–0.12 | 0–0.08 | 0–0.03 | 0.05–0.2 | 0–0.03 |
//! | tail-cutoff (fraction) | 0.3–0.5 | 0.9–1 | 0.8–0.95 | 0.9–1 | 0.95–1 | 0.7–0.9 | 0.95–1 |
//! | front-wing-height (m) | 0.08–0.22 | – | – | – | – | – | – |
//! | front-wing-chord (m) | 0.3–0.55 | – | – | – | – | – | – |
//! | rear-wing-height (m) | 0.8–0.95 | – | – | – | – | – | – |
//! | rear-wing-chord (m) | 0.25–0.45 | – | – | – | – | – | – |

use crate::rng::SplitMix;
use crate::{Error, Result};

use super::VoxelModel;

mod params;
mod shape;

pub use params::{Param, PARAM_COUNT};

/// A kind of car in the family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Open-wheel single-seater with front and rear wings and exposed tyres.
    Racer,
    /// Short two-box car whose steep hatch ends the roof at the tail.
    Hatchback,
    /// Three-box car: bonnet, cabin, boot.
    Saloon,
    /// Two-box car whose long roof runs to near-vertical rear doors.
    Estate,
    /// Tall box with a short, blunt nose and a vertical back.
    Van,
    /// Low, wide car with a long nose, a raked windscreen and a fastback.
    SportsCar,
    /// Cab with a steep back and an open bed behind it.
    Pickup,
}

impl Kind {
    /// Every kind, in the order a seed picks among them.
    pub const ALL: [Kind; 7] = [
        Kind::Racer,
        Kind::Hatchback,
        Kind::Saloon,
        Kind::Estate,
        Kind::Van,
        Kind::SportsCar,
        Kind::Pickup,
    ];

    /// The kind's name: `racer`, `hatchback`, `saloon`, `estate`, `van`, `sports-car`,
    /// `pickup`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Racer => "racer",
            Kind::Hatchback => "hatchback",
            Kind::Saloon => "saloon",
            Kind::Estate => "estate",
            Kind::Van => "van",
            Kind::SportsCar => "sports-car",
            Kind::Pickup => "pickup",
        }
    }

    /// The kind named `name`; the error lists the kinds.
    pub fn from_name(name: &str) -> Result<Kind> {
        Kind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                Error::invalid(format!(
                    "unknown kind of car {name:?}; kinds: {}",
                    kind_names().join(", ")
                ))
            })
    }

    /// The kind's range of `param`, `(low, high)` in the parameter's unit ([`Param::unit`]),
    /// or `None` when the kind does not use it.
    pub fn range(self, param: Param) -> Option<(f32, f32)> {
        params::range(self, param)
    }

    fn index(self) -> u64 {
        Kind::ALL.iter().position(|&k| k == self).unwrap_or(0) as u64
    }
}

/// The names of every kind, in [`Kind::ALL`]'s order.
pub fn kind_names() -> Vec<&'static str> {
    Kind::ALL.iter().map(|k| k.name()).collect()
}

/// Which use a seed is for: learning from, or measuring what was learnt on cars never seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Split {
    /// Seeds whose last decimal digit is 0 to 8.
    Training,
    /// Seeds whose last decimal digit is 9.
    HeldOut,
}

impl Split {
    /// The split `seed` belongs to: held out when `seed % 10 == 9`, training otherwise.
    pub fn of(seed: u64) -> Split {
        if seed % 10 == 9 {
            Split::HeldOut
        } else {
            Split::Training
        }
    }

    /// The split's seeds in increasing order from 0: training 0–8, 10–18, …; held out 9,
    /// 19, 29, …. Take as many as needed (`Split::Training.seeds().take(n)`).
    pub fn seeds(self) -> impl Iterator<Item = u64> {
        (0..=u64::MAX).filter(move |&s| Split::of(s) == self)
    }

    /// `training` or `held-out`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Training => "training",
            Split::HeldOut => "held-out",
        }
    }
}

/// Which kinds a seed may give and within which ranges their parameters lie.
///
/// [`Family::default`] is every kind at the ranges of the module table. [`Family::narrow`]
/// intersects a parameter's ranges with a caller's; a narrower family gives other cars for
/// the same seeds, the same family always the same ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    kinds: Vec<Kind>,
    /// Caller limits, `(low, high)`, per parameter.
    limits: [Option<(f32, f32)>; PARAM_COUNT],
}

impl Default for Family {
    fn default() -> Self {
        Family {
            kinds: Kind::ALL.to_vec(),
            limits: [None; PARAM_COUNT],
        }
    }
}

/// Draws per seed before giving up on a family whose narrowed ranges leave no car that fits.
const MAX_DRAWS: u64 = 256;
/// Sub-streams of a seed: which kind, and the parameters of each kind.
const KIND_STREAM: u64 = 0x6b69_6e64;
const PARAM_STREAM: u64 = 0x7061_7261_6d00;

impl Family {
    /// Every kind at its full ranges.
    pub fn all() -> Family {
        Family::default()
    }

    /// The kinds `kinds` (in this order for seeds' picks, repeats dropped) at their full
    /// ranges. Errors on an empty list.
    pub fn of(kinds: &[Kind]) -> Result<Family> {
        if kinds.is_empty() {
            return Err(Error::invalid(format!(
                "a family needs at least one kind of car; kinds: {}",
                kind_names().join(", ")
            )));
        }
        let mut unique = Vec::new();
        for &k in kinds {
            if !unique.contains(&k) {
                unique.push(k);
            }
        }
        Ok(Family {
            kinds: unique,
            limits: [None; PARAM_COUNT],
        })
    }

    /// The family with `param` limited to `low..=high` (in its unit) for every kind,
    /// intersected with each kind's range and with earlier limits. Errors when the bounds are
    /// not finite or `low > high`, when no kind of the family uses `param`, or when the
    /// intersection is empty for one of its kinds (naming that kind's range).
    pub fn narrow(mut self, param: Param, low: f32, high: f32) -> Result<Family> {
        let name = param.name();
        if !(low.is_finite() && high.is_finite() && low <= high) {
            return Err(Error::invalid(format!(
                "range of {name} must be finite with low <= high, got {low}..{high}"
            )));
        }
        let (low, high) = match self.limits[param as usize] {
            Some((lo, hi)) => (low.max(lo), high.min(hi)),
            None => (low, high),
        };
        if !self.kinds.iter().any(|k| k.range(param).is_some()) {
            return Err(Error::invalid(format!(
                "no kind of this family ({}) has a {name}",
                self.kind_list()
            )));
        }
        for &kind in &self.kinds {
            if let Some((lo, hi)) = kind.range(param) {
                if low.max(lo) > high.min(hi) {
                    return Err(Error::invalid(format!(
                        "{name} {low}..{high} {} leaves nothing of the {} range {lo}..{hi}",
                        param.unit(),
                        kind.name()
                    )));
                }
            }
        }
        self.limits[param as usize] = Some((low, high));
        Ok(self)
    }

    /// The family of `kinds` alone, keeping its limits: for a seed of one of those kinds it
    /// gives the same car as this family does. Errors on an empty list or a kind this family
    /// does not have.
    pub fn restrict(&self, kinds: &[Kind]) -> Result<Family> {
        if let Some(k) = kinds.iter().find(|k| !self.kinds.contains(k)) {
            return Err(Error::invalid(format!(
                "{} is not a kind of this family ({})",
                k.name(),
                self.kind_list()
            )));
        }
        let mut family = Family::of(kinds)?;
        family.limits = self.limits;
        Ok(family)
    }

    /// The kinds a seed may give, in the order of its pick.
    pub fn kinds(&self) -> &[Kind] {
        &self.kinds
    }

    /// The range of `param` for `kind` in this family (the kind's range within the family's
    /// limits), or `None` when the kind does not use it.
    pub fn range(&self, kind: Kind, param: Param) -> Option<(f32, f32)> {
        let (lo, hi) = kind.range(param)?;
        Some(match self.limits[param as usize] {
            Some((a, b)) => (lo.max(a), hi.min(b)),
            None => (lo, hi),
        })
    }

    /// The kind `seed` gives in this family.
    pub fn kind_of(&self, seed: u64) -> Kind {
        let bits = SplitMix::keyed(seed, KIND_STREAM, 0).next_u64();
        let pick = ((bits as u128 * self.kinds.len() as u128) >> 64) as usize;
        self.kinds[pick.min(self.kinds.len() - 1)]
    }

    /// The parameters of the car `seed` gives. A seed's parameters depend only on the seed,
    /// its kind and the family's ranges for that kind, so a family of one kind gives the same
    /// car as the full family does for a seed of that kind. Errors when the family's narrowed
    /// ranges leave no car that fits (after 256 draws).
    pub fn sample(&self, seed: u64) -> Result<CarParams> {
        let kind = self.kind_of(seed);
        for draw in 0..MAX_DRAWS {
            let mut stream = SplitMix::keyed(seed, PARAM_STREAM + kind.index(), draw);
            let mut values = [None; PARAM_COUNT];
            // One number per parameter, used or not, so each keeps its place in the stream.
            for param in Param::ALL {
                let u = stream.next_f64() as f32;
                if let Some((lo, hi)) = self.range(kind, param) {
                    values[param as usize] = Some((lo + (hi - lo) * u).clamp(lo, hi));
                }
            }
            let mut car = CarParams { seed, kind, values };
            let fits = if kind == Kind::Racer {
                shape::racer_fits(&car)
            } else {
                let cabin = shape::closed_cabin_length(&car);
                car.values[Param::CabinLength as usize] = Some(cabin);
                self.range(kind, Param::CabinLength)
                    .is_some_and(|(lo, hi)| (lo..=hi).contains(&cabin))
            };
            if fits {
                return Ok(car);
            }
        }
        Err(Error::invalid(format!(
            "no {} fits the family's ranges (seed {seed}, {MAX_DRAWS} draws): the cabin, or a racer's parts, do not fit the length; widen the ranges",
            kind.name()
        )))
    }

    fn kind_list(&self) -> String {
        let names: Vec<&str> = self.kinds.iter().map(|k| k.name()).collect();
        names.join(", ")
    }
}

/// The parameters of one generated car: its seed, kind and a value for each parameter the
/// kind uses.
#[derive(Debug, Clone, PartialEq)]
pub struct CarParams {
    seed: u64,
    kind: Kind,
    values: [Option<f32>; PARAM_COUNT],
}

impl CarParams {
    /// The seed the car was drawn from.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// The car's kind.
    pub fn kind(&self) -> Kind {
        self.kind
    }
    /// The split of the car's seed.
    pub fn split(&self) -> Split {
        Split::of(self.seed)
    }
    /// The value of `param` in its unit, or `None` when the kind does not use it.
    pub fn get(&self, param: Param) -> Option<f32> {
        self.values[param as usize]
    }
    /// Every parameter the kind uses with its value, in [`Param::ALL`]'s order.
    pub fn values(&self) -> impl Iterator<Item = (Param, f32)> + '_ {
        Param::ALL
            .into_iter()
            .filter_map(|p| self.get(p).map(|v| (p, v)))
    }
    /// The car's name: kind and seed, e.g. `hatchback-17`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.kind.name(), self.seed)
    }

    /// The car as a height map with `nx` columns along its length (see the module
    /// documentation). Errors on `nx` outside [`super::NX_RANGE`].
    pub fn build(&self, nx: usize) -> Result<VoxelModel> {
        super::preset::check_nx(nx, "generated cars")?;
        let length = self.get(Param::Length).unwrap_or(0.0);
        let width = self.get(Param::Width).unwrap_or(0.0);
        let dx = length / (nx - 2) as f32;
        let shape = shape::shape(self, dx);
        super::preset::voxelise(&self.name(), nx, length, width, shape::top(self), &*shape)
    }
}

impl VoxelModel {
    /// The car `seed` gives in `family` ([`Family::sample`], then [`CarParams::build`]) with
    /// `nx` columns along its length, named after its kind and seed (`van-42`).
    pub fn generate(seed: u64, family: &Family, nx: usize) -> Result<VoxelModel> {
        family.sample(seed)?.build(nx)
    }
}

/// The ranges of every parameter for every kind as the Markdown table of the module
/// documentation (so the documentation can be checked against the code).
pub fn range_table() -> String {
    let mut text = String::from("| parameter |");
    for kind in Kind::ALL {
        text += &format!(" {} |", kind.name());
    }
    text += "\n|---|";
    for _ in Kind::ALL {
        text += "---|";
    }
    text += "\n";
    for param in Param::ALL {
        text += &format!("| {} ({}) |", param.name(), param.unit());
        for kind in Kind::ALL {
            text += &match kind.range(param) {
                Some((lo, hi)) => format!(" {lo}–{hi} |"),
                None => " – |".to_string(),
            };
        }
        text += "\n";
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_module_documentation_shows_the_ranges_of_the_code() {
        let source = include_str!("mod.rs");
        let documented: String = source
            .lines()
            .filter_map(|l| l.strip_prefix("//! |"))
            .map(|l| format!("|{l}\n"))
            .collect();
        assert_eq!(documented, range_table());
    }
}
