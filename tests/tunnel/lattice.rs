//! The lattice tunnel sees shape: at equal frontal area and length, a rounded nose and a
//! tapered tail lower the drag, which the particle tunnel cannot see. Plus the lattice
//! tunnel's bookkeeping: warm starts, determinism across thread counts, clear errors.

use aero::flow::Collision;
use aero::flow::Velocities;
use aero::model::VoxelModel;
use aero::tunnel::{FarField, Solver, Tunnel, TunnelDef, WallModel};

const VOXEL: f32 = 0.25;
const NX: usize = 24;
const NY: usize = 8;
const H: f32 = 6.0;

/// A box car `NX × NY` columns, `H` voxels tall, with its height profile along x given by
/// `profile(x in 0..1)` as a fraction of `H` (1 = full height). Every body keeps one
/// full-height column, so frontal areas are equal.
fn body(profile: impl Fn(f32) -> f32) -> VoxelModel {
    let (nx, ny) = (NX + 2, NY + 2);
    let mut heights = vec![0.0; nx * ny];
    for j in 1..=NY {
        for i in 1..=NX {
            let x = (i - 1) as f32 / (NX - 1) as f32;
            let h = (H * profile(x)).round().clamp(1.0, H);
            heights[j * nx + i] = h * VOXEL;
        }
    }
    VoxelModel::from_heights(nx, ny, VOXEL, heights).unwrap()
}

fn blunt() -> VoxelModel {
    body(|_| 1.0)
}

/// Elliptic nose over the first quarter.
fn rounded_nose(x: f32) -> f32 {
    if x < 0.25 {
        let t = 1.0 - x / 0.25;
        (1.0 - t * t).sqrt().max(0.34)
    } else {
        1.0
    }
}

/// Linear taper over the last 40 %, down to a third of the height: a 23° slant.
fn tapered_tail(x: f32) -> f32 {
    if x > 0.6 {
        1.0 - (x - 0.6) / 0.4 * (2.0 / 3.0)
    } else {
        1.0
    }
}

/// Linear taper over the last 40 %, down to two thirds of the height: a 12° slant.
fn gentle_tail(x: f32) -> f32 {
    if x > 0.6 {
        1.0 - (x - 0.6) / 0.4 * (1.0 / 3.0)
    } else {
        1.0
    }
}

fn lattice_def() -> TunnelDef {
    TunnelDef {
        solver: Solver::Lattice,
        lattice_max_steps: 6000,
        ..TunnelDef::default()
    }
}

fn drag(model: &VoxelModel) -> aero::tunnel::Metrics {
    let m = *Tunnel::new(model, &lattice_def()).unwrap().run().unwrap();
    eprintln!(
        "{}: drag {:.2} ± {:.2} N, Cd {:.3}, A {:.3} m², {} steps, converged {}",
        model.name(),
        m.drag_force,
        m.drag_force_stderr,
        m.drag_coefficient,
        m.frontal_area,
        m.lattice_steps,
        m.converged
    );
    m
}

#[test]
fn rounded_nose_and_tapered_tail_lower_the_drag_at_equal_frontal_area() {
    let box_ = drag(&blunt().with_name("blunt box"));
    let gentle = drag(&body(gentle_tail).with_name("12° tail"));
    let steep = drag(&body(tapered_tail).with_name("23° tail"));
    let both = drag(&body(|x| rounded_nose(x).min(tapered_tail(x))).with_name("nose and tail"));
    for m in [&gentle, &steep, &both] {
        assert_eq!(box_.frontal_area, m.frontal_area);
    }
    for m in [&box_, &gentle, &steep, &both] {
        // The wakes shed unsteadily, so a run may end at the step cap without its mean
        // settling; the standard errors below say how well the means are known.
        assert!(m.drag_force > 0.0 && m.drag_force.is_finite());
    }
    // "Clearly lower": by at least 5 % and by more than three standard errors of the
    // difference.
    let clearly_below = |a: &aero::tunnel::Metrics, b: &aero::tunnel::Metrics| {
        let noise = (a.drag_force_stderr.powi(2) + b.drag_force_stderr.powi(2)).sqrt();
        a.drag_force < 0.95 * b.drag_force && b.drag_force - a.drag_force > 3.0 * noise
    };
    assert!(clearly_below(&both, &box_), "both {both:?} vs box {box_:?}");
    // A slanted tail lowers the drag. Which slant lowers it more (for the Ahmed body 12°
    // more than 23°, Ahmed, Ramm & Faltin 1984) this grid cannot say: the tail is six
    // cells tall, and the grid study (BENCHMARKS.md, "Grid and domain") finds the ranking
    // of such tails changing with the resolution. It held in the closed test section and
    // not in the open one, so it is not asserted.
    for tail in [&gentle, &steep] {
        assert!(
            tail.drag_force < box_.drag_force,
            "{tail:?} vs box {box_:?}"
        );
    }
    assert!(both.drag_force < steep.drag_force, "the nose helps too");
}

#[test]
fn particle_tunnel_sees_only_frontal_area() {
    // The contrast that motivates the lattice tunnel: same drag for every body.
    let def = TunnelDef {
        particles: 4096,
        bursts: 2,
        ..TunnelDef::default()
    };
    let a = aero::tunnel::evaluate(&blunt(), &def).unwrap();
    let b = aero::tunnel::evaluate(&body(tapered_tail), &def).unwrap();
    assert!((a.drag_force - b.drag_force).abs() < 1e-6 * a.drag_force);
}

/// A laminar lattice (Re 1000 on the car length) whose drag settles to a steady value.
fn laminar_def(threads: u32) -> TunnelDef {
    TunnelDef {
        solver: Solver::Lattice,
        lattice_reynolds: 1000.0,
        lattice_tolerance: 0.01,
        lattice_max_steps: 12_000,
        threads,
        ..TunnelDef::default()
    }
}

#[test]
fn warm_start_after_a_one_column_edit_takes_a_fraction_of_the_cold_steps() {
    let model = body(tapered_tail);
    let mut tunnel = Tunnel::new(&model, &laminar_def(0)).unwrap();
    let cold = *tunnel.run().unwrap();
    assert!(cold.converged, "cold run: {} steps", cold.lattice_steps);
    let mut heights = model.heights().to_vec();
    let (nx, j, i) = (NX + 2, NY / 2, NX - 3);
    heights[j * nx + i] -= VOXEL;
    tunnel.set_heights(&heights).unwrap();
    let warm = *tunnel.run().unwrap();
    assert!(warm.converged, "warm run: {} steps", warm.lattice_steps);
    let fresh = *Tunnel::new(
        &VoxelModel::from_heights(nx, NY + 2, VOXEL, heights).unwrap(),
        &laminar_def(0),
    )
    .unwrap()
    .run()
    .unwrap();
    eprintln!(
        "cold {} steps, warm {} steps; warm drag {:.3} N vs fresh {:.3} N",
        cold.lattice_steps, warm.lattice_steps, warm.drag_force, fresh.drag_force
    );
    // A warm start is judged on windows of a fifth of a car passage (BENCHMARKS.md has the
    // F1 figures: 12 % of the cold steps; this short body took 15 %).
    assert!(
        5 * warm.lattice_steps <= cold.lattice_steps,
        "warm {} vs cold {}",
        warm.lattice_steps,
        cold.lattice_steps
    );
    // Warm and cold runs of the edited car agree within the tolerance's reach.
    assert!((warm.drag_force - fresh.drag_force).abs() < 0.02 * fresh.drag_force);
}

#[test]
fn lattice_results_do_not_depend_on_the_thread_count() {
    let model = body(rounded_nose);
    let short = |threads| TunnelDef {
        lattice_max_steps: 600,
        ..laminar_def(threads)
    };
    let one = *Tunnel::new(&model, &short(1)).unwrap().run().unwrap();
    let two = *Tunnel::new(&model, &short(2)).unwrap().run().unwrap();
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&two).unwrap()
    );
    assert!(one.drag_force.is_finite() && one.reynolds_number == 1000.0);
}

#[test]
fn the_collision_is_a_tunnel_setting_and_trt_reaches_the_lattice() {
    let model = blunt();
    let run = |collision| {
        let def = TunnelDef {
            lattice_max_steps: 400,
            lattice_reynolds: 200.0,
            lattice_collision: collision,
            ..laminar_def(0)
        };
        *Tunnel::new(&model, &def).unwrap().run().unwrap()
    };
    assert_eq!(
        TunnelDef::default().lattice_collision,
        Collision::Regularised
    );
    let (regularised, trt) = (run(Collision::Regularised), run(Collision::Trt));
    assert!(regularised.drag_force.is_finite() && trt.drag_force.is_finite());
    // The two operators place the walls differently, so the same flow gives another drag;
    // the same operator twice gives the same bits.
    assert_ne!(regularised.drag_force, trt.drag_force);
    assert_eq!(trt.drag_force, run(Collision::Trt).drag_force);
    // And from TOML, as `--config` and `[tunnel]` take it.
    let def: TunnelDef =
        toml::from_str("solver = \"lattice\"\nlattice_collision = \"trt\"\n").unwrap();
    assert_eq!(def.lattice_collision, Collision::Trt);
}

#[test]
fn an_open_far_field_frees_the_drag_from_the_tunnel_size() {
    // The blunt box in its default tunnel (margins of 0.5, 1, 0.75 and 1.5 times its
    // length, length, width and height upstream, downstream, at each side and above) and in
    // one with every margin doubled, a steady laminar flow at Re 200.
    let model = blunt();
    let run = |far_field, scale: f32| {
        let (length, width, height) = (6.5, 2.5, 1.5);
        let def = TunnelDef {
            lattice_reynolds: 200.0,
            lattice_collision: Collision::Trt,
            lattice_far_field: far_field,
            margin_upstream: scale * 0.5 * length,
            margin_downstream: scale * length,
            margin_side: scale * 0.75 * width,
            margin_top: scale * 1.5 * height,
            ..laminar_def(0)
        };
        let m = *Tunnel::new(&model, &def).unwrap().run().unwrap();
        eprintln!(
            "{far_field:?} x{scale}: drag {:.1} ± {:.1} N, blockage {:.3}",
            m.drag_force, m.drag_force_stderr, m.blockage_ratio
        );
        m
    };
    assert_eq!(TunnelDef::default().lattice_far_field, FarField::Open);
    let change = |a: &aero::tunnel::Metrics, b: &aero::tunnel::Metrics| {
        (a.drag_force - b.drag_force) / b.drag_force
    };
    let (open, open2) = (run(FarField::Open, 1.0), run(FarField::Open, 2.0));
    let (slip, slip2) = (run(FarField::Slip, 1.0), run(FarField::Slip, 2.0));
    assert!(open.blockage_ratio > 0.1 && open2.blockage_ratio < 0.06);
    // Slip walls crowd the box: its drag falls by over 10 % when they move away. Open
    // faces let the displaced air out: a few per cent.
    assert!(change(&slip, &slip2) > 0.10, "slip {slip:?} vs {slip2:?}");
    assert!(
        change(&open, &open2).abs() < 0.04,
        "open {open:?} vs {open2:?}"
    );
    // Both head for the same unbounded stream, from either side.
    assert!(open.drag_force < slip2.drag_force && slip2.drag_force < slip.drag_force);
    let def: TunnelDef =
        toml::from_str("solver = \"lattice\"\nlattice_far_field = \"slip\"\n").unwrap();
    assert_eq!(def.lattice_far_field, FarField::Slip);
}

#[test]
fn the_law_of_the_wall_takes_the_excess_friction_off_a_long_flat_body() {
    // A slab one voxel tall and 24 long at the car's own Reynolds number (about 5·10⁶):
    // its drag is mostly the friction on its top. No-slip bounce-back feeds that the
    // subgrid model's eddy viscosity, tens of times a turbulent layer's stress; the law of
    // the wall sets it to the layer's (732 against 1016 N measured; the top's share, 201
    // against 503 N).
    let model = body(|_| 0.0);
    let run = |wall_model| {
        let def = TunnelDef {
            solver: Solver::Lattice,
            lattice_wall_model: wall_model,
            lattice_max_steps: 6000,
            ..TunnelDef::default()
        };
        let mut tunnel = Tunnel::new(&model, &def).unwrap();
        let m = *tunnel.run().unwrap();
        let layout = tunnel.lattice_layout().unwrap();
        assert_eq!(layout.wall_model, wall_model);
        let parts = *tunnel
            .drag_breakdown()
            .expect("a lattice run has a breakdown");
        eprintln!(
            "{wall_model:?}: drag {:.2} ± {:.2} N at Re {:.3e}, {parts:?}",
            m.drag_force, m.drag_force_stderr, layout.reynolds_number
        );
        // Every link the car takes momentum from belongs to one kind of cell; the faces'
        // drag is their pressure and their friction.
        let kinds: f64 = parts.rows().iter().map(|(_, n)| n).sum();
        assert!(
            (kinds - m.drag_force).abs() <= 1e-9 * m.drag_force.abs()
                && (parts.momentum_exchange - m.drag_force).abs() <= 1e-9 * m.drag_force.abs(),
            "{parts:?} against {m:?}"
        );
        let faces = parts.face_pressure_drag + parts.face_friction;
        assert!((parts.face_drag - faces).abs() <= 1e-9 * faces.abs());
        assert!(parts.face_friction > 0.0, "{parts:?}");
        (m, parts)
    };
    assert_eq!(TunnelDef::default().lattice_wall_model, WallModel::Spalding);
    let ((law, law_parts), (no_slip, no_slip_parts)) =
        (run(WallModel::Spalding), run(WallModel::NoSlip));
    // The law of the wall acts on the friction of the slab's top, not on the pressure
    // before and behind it.
    let top = |p: &aero::tunnel::DragBreakdown| p.flat + p.flat_at_edge;
    assert!(
        top(&law_parts) < 0.5 * top(&no_slip_parts),
        "{law_parts:?} against {no_slip_parts:?}"
    );
    assert!(law_parts.front > 0.0 && law_parts.face_pressure_drag > 0.0);
    assert!(law.converged && no_slip.converged);
    assert!(
        law.drag_force < 0.9 * no_slip.drag_force,
        "law of the wall {law:?}, no-slip {no_slip:?}"
    );
    assert!(law.drag_force > 0.0);
    let def: TunnelDef =
        toml::from_str("solver = \"lattice\"\nlattice_wall_model = \"no-slip\"\n").unwrap();
    assert_eq!(def.lattice_wall_model, WallModel::NoSlip);
    assert!(toml::from_str::<TunnelDef>("lattice_wall_model = \"slippy\"\n").is_err());
}

#[test]
fn an_unstable_lattice_setting_is_refused_with_the_fields_named() {
    let def = TunnelDef {
        solver: Solver::Lattice,
        lattice_smagorinsky: 0.0,
        ..TunnelDef::default()
    };
    let err = Tunnel::new(&blunt(), &def).err().unwrap().to_string();
    assert!(
        err.contains("lattice_smagorinsky") && err.contains("lattice_reynolds"),
        "{err}"
    );
    let def = TunnelDef {
        solver: Solver::Lattice,
        lattice_speed: 0.5,
        ..TunnelDef::default()
    };
    let err = Tunnel::new(&blunt(), &def).err().unwrap().to_string();
    assert!(err.contains("lattice_speed"), "{err}");
}

/// D3Q27 in the tunnel at the car's own Reynolds number: a small car converges, with its
/// drag of the order of D3Q19's. (With the cell itself as the source of every slip-face
/// reflection, the edges of the sides and the top made mass, and this run diverged within
/// 257 steps.) On a car three cells tall the two sets' regularised walls differ by half:
/// the gap is the resolution's, not the tunnel's faces' (a sphere in `aero validate` at Re
/// 100, in slip walls: 7.5 % at radius 4, 2.5 % at radius 8; the F1: 31 % at 32 columns,
/// 19 % at 64).
#[test]
fn d3q27_converges_in_the_tunnel_on_a_small_car() {
    let (nx, ny) = (14, 6);
    let mut heights = vec![0.0; nx * ny];
    for j in 1..ny - 1 {
        for i in 1..nx - 1 {
            heights[j * nx + i] = if i < 4 { 2.0 } else { 3.0 } * VOXEL;
        }
    }
    let car = VoxelModel::from_heights(nx, ny, VOXEL, heights).unwrap();
    let run = |velocities| {
        let def = TunnelDef {
            solver: Solver::Lattice,
            lattice_tolerance: 0.01,
            lattice_max_steps: 3000,
            lattice_velocity_set: velocities,
            ..TunnelDef::default()
        };
        *Tunnel::new(&car, &def).unwrap().run().unwrap()
    };
    let (q19, q27) = (run(Velocities::D3Q19), run(Velocities::D3Q27));
    eprintln!(
        "drag D3Q19 {:.2} N ({} steps), D3Q27 {:.2} N ({} steps)",
        q19.drag_force, q19.lattice_steps, q27.drag_force, q27.lattice_steps
    );
    assert!(q19.converged && q27.converged, "{q19:?} {q27:?}");
    assert!(
        (q27.drag_force - q19.drag_force).abs() < 0.6 * q19.drag_force,
        "D3Q27 {q27:?} vs D3Q19 {q19:?}"
    );
}

/// A design taller than the lattice's domain gets a taller lattice, built cold: it is
/// measured as a fresh tunnel measures it, to the bit, and its frontal area and drag
/// describe the same car. A domain over the cell limit is refused, naming the height.
#[test]
fn a_design_taller_than_the_lattice_rebuilds_it() {
    let car = blunt();
    let def = TunnelDef {
        lattice_max_steps: 64,
        ..laminar_def(0)
    };
    let mut tunnel = Tunnel::new(&car, &def).unwrap();
    tunnel.run().unwrap();
    let mut heights = car.heights().to_vec();
    heights[(NY / 2) * (NX + 2) + NX / 2] = 5.0;
    tunnel.set_heights(&heights).unwrap();
    assert_eq!(tunnel.domain_height(), 5.0);
    let edited = *tunnel.run().unwrap();
    let tall = VoxelModel::from_heights(NX + 2, NY + 2, VOXEL, heights.clone()).unwrap();
    let fresh = *Tunnel::new(&tall, &def).unwrap().run().unwrap();
    assert_eq!(
        serde_json::to_string(&edited).unwrap(),
        serde_json::to_string(&fresh).unwrap()
    );
    let plane = tunnel.flow_plane().unwrap();
    assert!(
        plane.nz as f64 * plane.cell_size > 5.0,
        "{} cells tall",
        plane.nz
    );

    let fine = TunnelDef {
        lattice_cells_per_voxel: 8,
        ..def
    };
    let mut tunnel = Tunnel::new(&car, &fine).unwrap();
    heights[0] = 999.0;
    let err = tunnel.set_heights(&heights).unwrap_err().to_string();
    assert!(err.contains("999 m") && err.contains("limit"), "{err}");
    assert_eq!(tunnel.heights(), car.heights());
}

/// `step(n)` runs exactly `n` lattice steps, odd counts too (a design edit after them still
/// applies), and a lattice has not converged before a run says so.
#[test]
fn a_lattice_steps_exactly_as_asked_and_has_not_converged_before_a_run() {
    let car = blunt();
    let mut tunnel = Tunnel::new(&car, &laminar_def(0)).unwrap();
    assert!(!tunnel.metrics().converged);
    tunnel.step(3).unwrap();
    assert_eq!(tunnel.metrics().lattice_steps, 3);
    assert!(!tunnel.metrics().converged);
    let mut heights = car.heights().to_vec();
    heights[(NY / 2) * (NX + 2) + NX / 2] -= VOXEL;
    tunnel.set_heights(&heights).unwrap();
    assert!(!tunnel.metrics().converged);
    tunnel.step(1).unwrap();
    assert_eq!(tunnel.metrics().lattice_steps, 1);
    assert!(tunnel.metrics().drag_force.is_finite());
    tunnel.step(0).unwrap();
    assert_eq!(tunnel.metrics().lattice_steps, 1);
}

/// A cancel from another thread stops a lattice at the end of the step in progress: on a
/// lattice whose 64 steps take seconds, the run returns after a few steps, not at the next
/// multiple of 64, and the tunnel runs again afterwards.
#[test]
fn a_cancel_stops_the_lattice_within_a_step() {
    let def = TunnelDef {
        lattice_cells_per_voxel: 4,
        ..laminar_def(0)
    };
    let mut tunnel = Tunnel::new(&blunt(), &def).unwrap();
    // Builds the lattice (1.6 M cells) before the clock starts.
    tunnel.step(2).unwrap();
    let flag = tunnel.cancel_flag();
    let err = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(50));
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        tunnel.step(10_000).unwrap_err()
    });
    let message = err.to_string();
    assert!(matches!(err, aero::Error::Cancelled(_)), "{message}");
    let steps: u64 = message
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no step count in {message:?}"));
    assert!(steps < 64, "{message}");
    tunnel.step(2).unwrap();
    assert_eq!(tunnel.metrics().lattice_steps, 2);
}
