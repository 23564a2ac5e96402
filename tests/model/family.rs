//! The procedural family of cars: determinism, ranges, kinds that look like themselves,
//! disjoint splits, bad input, and generated cars in both tunnels.

use aero::model::family::{Family, Kind, Param, Split};
use aero::model::{VoxelModel, BODIES, PRESETS};
use aero::tunnel::{Solver, Tunnel, TunnelDef};
use aero::Error;

fn bits(model: &VoxelModel) -> Vec<u32> {
    model.heights().iter().map(|h| h.to_bits()).collect()
}

#[test]
fn the_same_seed_gives_the_same_bits_on_any_thread() {
    let family = Family::all();
    let serial: Vec<Vec<u32>> = (0..24)
        .map(|seed| bits(&VoxelModel::generate(seed, &family, 48).unwrap()))
        .collect();
    let parallel: Vec<Vec<u32>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..24u64)
            .rev()
            .map(|seed| {
                let family = &family;
                scope.spawn(move || bits(&VoxelModel::generate(seed, family, 48).unwrap()))
            })
            .collect();
        let mut out: Vec<Vec<u32>> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        out.reverse();
        out
    });
    assert_eq!(serial, parallel);
    // Different seeds give different cars.
    assert_ne!(serial[0], serial[1]);
    // A seed's parameters depend only on its kind's stream: the full family and a family of
    // that kind alone give the same car.
    for seed in 0..30 {
        let params = family.sample(seed).unwrap();
        let alone = Family::of(&[params.kind()]).unwrap().sample(seed).unwrap();
        assert_eq!(params, alone, "seed {seed}");
    }
}

/// Occupied extent: (first i, last i, first j, last j).
fn occupied(m: &VoxelModel) -> (usize, usize, usize, usize) {
    let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0, usize::MAX, 0);
    for j in 0..m.ny() {
        for i in 0..m.nx() {
            if m.height(i, j) > 0.0 {
                (i0, i1, j0, j1) = (i0.min(i), i1.max(i), j0.min(j), j1.max(j));
            }
        }
    }
    (i0, i1, j0, j1)
}

#[test]
fn parameters_stay_within_their_ranges_and_the_car_has_their_size() {
    let family = Family::all();
    for seed in 0..1500 {
        let params = family.sample(seed).unwrap();
        let kind = params.kind();
        for param in Param::ALL {
            match (kind.range(param), params.get(param)) {
                (Some((lo, hi)), Some(v)) => assert!(
                    (lo..=hi).contains(&v),
                    "seed {seed} {}: {} = {v} outside {lo}..={hi}",
                    kind.name(),
                    param.name()
                ),
                (None, None) => {}
                (range, value) => panic!(
                    "seed {seed} {}: {} range {range:?} value {value:?}",
                    kind.name(),
                    param.name()
                ),
            }
        }
        if seed % 10 == 0 {
            let m = params.build(64).unwrap();
            let dx = m.voxel_size();
            let (i0, i1, j0, j1) = occupied(&m);
            assert_eq!((i0, i1, j0, j1), (1, 62, 1, m.ny() - 2), "seed {seed}");
            let length = params.get(Param::Length).unwrap();
            let width = params.get(Param::Width).unwrap();
            assert!((62.0 * dx - length).abs() < 1e-4 * length);
            assert!(((j1 - j0 + 1) as f32 * dx - width).abs() <= 0.5 * dx + 1e-5);
            let tallest = params.get(Param::RideHeight).unwrap()
                + params
                    .get(Param::RoofHeight)
                    .unwrap()
                    .max(params.get(Param::RearWingHeight).unwrap_or(0.0));
            assert!(m.max_height() <= tallest + 0.15 + dx, "seed {seed}");
            assert!(m.heights().iter().all(|&h| h >= 0.0 && h.is_finite()));
        }
    }
    // A narrowed family keeps to its narrower range, also restricted to one of its kinds.
    let narrow = Family::of(&[Kind::Saloon, Kind::Van])
        .unwrap()
        .narrow(Param::Length, 4.6, 4.8)
        .unwrap()
        .narrow(Param::RideHeight, 0.15, 0.2)
        .unwrap();
    for seed in 0..300 {
        let p = narrow.sample(seed).unwrap();
        assert!([Kind::Saloon, Kind::Van].contains(&p.kind()));
        assert!((4.6..=4.8).contains(&p.get(Param::Length).unwrap()));
        let ride = p.get(Param::RideHeight).unwrap();
        let (lo, hi) = p.kind().range(Param::RideHeight).unwrap();
        assert!((0.15f32.max(lo)..=0.2f32.min(hi)).contains(&ride));
        let alone = narrow.restrict(&[p.kind()]).unwrap().sample(seed).unwrap();
        assert_eq!(alone, p);
    }
    assert!(narrow.restrict(&[Kind::Racer]).is_err());
}

/// A kind told from the height map alone, by features a person would use.
fn classify(m: &VoxelModel) -> Kind {
    let (nx, ny, dx) = (m.nx(), m.ny(), m.voxel_size());
    let length = (nx - 2) as f32 * dx;
    let top = m.max_height();
    // Plan area of tyres standing above the bodywork (fixed columns), m².
    let tyres = m
        .heights()
        .iter()
        .zip(m.editable())
        .filter(|(&h, &e)| h > 0.0 && !e)
        .count() as f32
        * dx
        * dx;
    let column = |x: f32| (1 + (x / dx) as usize).min(nx - 2);
    // A pickup's bed: the centre well below the side walls, near the tail.
    let bed = column(length - 0.6);
    let side = (0..ny)
        .map(|j| m.height(bed, j))
        .find(|&h| h > 0.0)
        .unwrap();
    let centre = m.height(bed, ny / 2);
    // A saloon's boot: the centre well below the roof, half a metre from the tail.
    let boot = m.height(column(length - 0.55), ny / 2);
    if tyres >= 0.4 && top < 1.15 {
        Kind::Racer
    } else if side - centre >= 0.2 {
        Kind::Pickup
    } else if top >= 1.85 {
        Kind::Van
    } else if top < 1.25 {
        Kind::SportsCar
    } else if length < 4.35 {
        Kind::Hatchback
    } else if top - boot >= 0.15 {
        Kind::Saloon
    } else {
        Kind::Estate
    }
}

#[test]
fn every_kind_appears_and_is_told_apart_from_its_height_map() {
    let family = Family::all();
    let first: Vec<Kind> = Split::Training
        .seeds()
        .take(100)
        .map(|s| family.kind_of(s))
        .collect();
    for kind in Kind::ALL {
        assert!(first.contains(&kind), "{} in the first 100", kind.name());
    }
    for kind in Kind::ALL {
        let family = Family::of(&[kind]).unwrap();
        for seed in 0..25 {
            let m = VoxelModel::generate(seed, &family, 96).unwrap();
            assert_eq!(m.name(), format!("{}-{seed}", kind.name()));
            assert_eq!(classify(&m), kind, "{}", m.name());
        }
    }
    // Racers have wings: the front wing spans nearly the whole width, low.
    let racer = Family::of(&[Kind::Racer]).unwrap();
    for seed in 0..10 {
        let p = racer.sample(seed).unwrap();
        let m = p.build(96).unwrap();
        let i = 1 + (0.5 * p.get(Param::FrontWingChord).unwrap() / m.voxel_size()) as usize;
        let span: Vec<f32> = (0..m.ny()).map(|j| m.height(i, j)).collect();
        let covered = span.iter().filter(|&&h| h > 0.0).count();
        assert!(covered as f32 >= 0.8 * (m.ny() - 2) as f32, "racer {seed}");
        assert!(span.iter().all(|&h| h <= 0.45), "racer {seed}: {span:?}");
    }
}

#[test]
fn training_and_held_out_seeds_are_disjoint_and_no_seed_is_a_preset() {
    let training: Vec<u64> = Split::Training.seeds().take(2000).collect();
    let held_out: Vec<u64> = Split::HeldOut.seeds().take(300).collect();
    assert_eq!(&training[..10], &[0, 1, 2, 3, 4, 5, 6, 7, 8, 10]);
    assert_eq!(&held_out[..3], &[9, 19, 29]);
    assert!(training.iter().all(|&s| Split::of(s) == Split::Training));
    assert!(held_out.iter().all(|&s| Split::of(s) == Split::HeldOut));
    assert!(training.iter().all(|s| !held_out.contains(s)));
    assert!(training.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(Split::of(u64::MAX), Split::Training); // ...615
    assert_eq!(Split::of(u64::MAX - 6), Split::HeldOut); // ...609
                                                         // Generated cars are named after their kind and seed, never a preset, and none is one.
    let presets: Vec<VoxelModel> = PRESETS
        .iter()
        .chain(BODIES)
        .map(|p| VoxelModel::preset(p, 64).unwrap())
        .collect();
    for seed in training.iter().chain(&held_out).take(200) {
        let car = VoxelModel::generate(*seed, &Family::all(), 64).unwrap();
        assert!(!PRESETS.contains(&car.name()) && !BODIES.contains(&car.name()));
        assert!(presets.iter().all(|p| p.heights() != car.heights()));
    }
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let invalid = |r: aero::Result<_>| match r {
        Err(Error::InvalidArgument(m)) => m.message,
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted"),
    };
    let family = Family::all();
    let m = invalid(VoxelModel::generate(1, &family, 8).map(|_| ()));
    assert!(m.contains("nx = 8") && m.contains("16..=2048"), "{m}");
    invalid(VoxelModel::generate(1, &family, 4096).map(|_| ()));
    let m = invalid(Kind::from_name("boat").map(|_| ()));
    assert!(m.contains("\"boat\"") && m.contains("sports-car"), "{m}");
    let m = invalid(Param::from_name("spoiler").map(|_| ()));
    assert!(m.contains("roof-height"), "{m}");
    invalid(Family::of(&[]).map(|_| ()));
    for (lo, hi) in [(f32::NAN, 1.0), (2.0, 1.0), (0.0, f32::INFINITY)] {
        let m = invalid(Family::all().narrow(Param::Length, lo, hi).map(|_| ()));
        assert!(m.contains("length"), "{m}");
    }
    // Outside one kind's range: that kind and its range are named.
    let m = invalid(Family::all().narrow(Param::Length, 6.0, 7.0).map(|_| ()));
    assert!(m.contains("racer") && m.contains("4.6..5.6"), "{m}");
    // A parameter no kind of the family has.
    let m = invalid(
        Family::of(&[Kind::Van])
            .unwrap()
            .narrow(Param::FrontWingChord, 0.3, 0.4)
            .map(|_| ()),
    );
    assert!(m.contains("front-wing-chord"), "{m}");
    // Ranges that leave no cabin that fits: an error, not a loop or a panic.
    let cramped = Family::of(&[Kind::Saloon])
        .unwrap()
        .narrow(Param::Length, 4.5, 4.5)
        .unwrap()
        .narrow(Param::DeckLength, 1.0, 1.0)
        .unwrap()
        .narrow(Param::CabinPosition, 0.34, 0.34)
        .unwrap()
        .narrow(Param::CabinLength, 1.6, 1.6)
        .unwrap();
    let m = invalid(cramped.sample(3).map(|_| ()));
    assert!(m.contains("saloon") && m.contains("widen"), "{m}");
    // Any seed at all gives a car.
    for seed in [u64::MAX, u64::MAX - 1, 1 << 63, 12_345_678_901] {
        VoxelModel::generate(seed, &family, 16).unwrap();
    }
}

#[test]
fn a_generated_car_evaluates_in_the_lattice_and_the_particle_tunnel() {
    let car = VoxelModel::generate(12, &Family::all(), 32).unwrap();
    let lattice = TunnelDef {
        solver: Solver::Lattice,
        lattice_max_steps: 300,
        threads: 2,
        ..TunnelDef::default()
    };
    let m = *Tunnel::new(&car, &lattice).unwrap().run().unwrap();
    assert!(m.drag_force.is_finite() && m.drag_force > 0.0, "{m:?}");
    let particles = TunnelDef {
        particles: 4096,
        bursts: 2,
        threads: 2,
        ..TunnelDef::default()
    };
    let m = aero::tunnel::evaluate(&car, &particles).unwrap();
    assert!(m.drag_force > 0.0 && m.particles_hit > 0, "{m:?}");
    assert_eq!(m.heightmap_sum, car.heightmap_sum());
}
