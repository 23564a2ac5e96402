//! `Lattice`: the populations of one box of cells and the time step that advances them.
//!
//! **Storage.** One lattice in memory, structure of arrays (`f[i][cell]`, FP32), streamed in
//! place with the AA pattern (Bailey et al. 2009): an *even* step reads each cell's populations
//! from its own slots, collides and writes them back to the opposite slots of the same cell;
//! an *odd* step reads the populations that the neighbours left pointing at the cell,
//! collides and writes each one into the neighbour it travels to. Every slot is then read and
//! written by exactly one cell per step, so cells update in parallel without a second copy of
//! the lattice and the result does not depend on the order (or the number of threads).
//!
//! **Boundaries.** The box carries a one-cell ghost shell. A population that would come from a
//! solid cell or a ghost is computed from what the cell itself sent out one step before
//! (half-way bounce-back, moving-wall bounce-back), from what the cell the reflected path
//! starts at sent (specular reflection on slip faces) or from an equilibrium
//! (inlet, outlet); with a wall function (`wall_function.rs`) the solid links' bounce-back
//! moves with the air so that the wall takes the law of the wall's stress. Cells that touch
//! anything but fluid (after wrap-around on periodic
//! axes), and the cells of the two x faces, take that general path; all others take a
//! straight path with the fixed offsets of their row (wrapped on a periodic y or z face). The
//! face rules live in `boundary.rs`, the gathers in `links.rs`, and the row kernel that
//! drives them, `LANES` cells at a time, in `bulk.rs`.
//!
//! **Forces** come from momentum exchange on the links between fluid and solid cells.
//!
//! **Kernels.** The step is compiled twice: for baseline x86-64 (SSE2) and with AVX2 and FMA,
//! and the lattice picks one when it is built ([`InstructionSet`]). Both give the same result for
//! any number of threads; they differ from each other in the last bits, because a fused
//! multiply-add rounds once where the baseline rounds twice.

use rayon::prelude::*;

use super::boundary::Boundary;
use super::collide::{equilibrium, Collision, Relaxation};
use super::domain::Domain;
pub use super::instruction_set::InstructionSet;
use super::stencil::VelocitySet;
pub use super::tally::StepTally;
use super::wall_function::WallFunction;
use super::wall_kind::WallKind;
use crate::{Error, Result};

pub(super) const FLUID: u8 = 0;
pub(super) const SOLID: u8 = 1;
const GHOST: u8 = 2;

/// A raw pointer that worker threads share; the AA pattern guarantees that no two cells of
/// one step touch the same slot.
#[derive(Clone, Copy)]
pub(super) struct Shared<T>(pub(super) *mut T);
// SAFETY: a `Shared` is only dereferenced inside the unsafe row kernel, whose contract keeps
// the threads of a step on disjoint slots; the pointer itself is plain data.
unsafe impl<T> Send for Shared<T> {}
// SAFETY: as for `Send`.
unsafe impl<T> Sync for Shared<T> {}

/// The lattice of one velocity set `V` of `Q` directions. The set is a type, not a value, so
/// the compiler sees the directions and weights as constants and folds them into the kernel.
#[derive(Clone)]
pub struct LatticeOf<const Q: usize, V: VelocitySet<Q>> {
    pub(super) set: std::marker::PhantomData<V>,
    pub(super) n: [usize; 3],
    pub(super) stride: [usize; 3],
    pub(super) cells: usize,
    pub(super) f: Vec<f32>,
    pub(super) flag: Vec<u8>,
    /// Per cell: whether it is a fluid cell that takes the gathered path rather than the
    /// bulk path (`update_gathers`).
    pub(super) gathers: Vec<bool>,
    /// Per cell: where a fluid cell touches the solid, [`WallKind::Away`] if it does not
    /// (`update_gathers`).
    pub(super) wall_kind: Vec<WallKind>,
    /// The face rules, their links and their state.
    pub(super) boundary: Boundary<Q>,
    pub(super) relax: Relaxation,
    /// The relaxation of the cells next to a solid ([`Self::set_wall_collision`]), when it
    /// differs from the bulk's.
    pub(super) wall_relax: Option<Relaxation>,
    pub(super) force: Option<[f32; 3]>,
    /// The law of the wall at solid links, or plain bounce-back.
    pub(super) wall: Option<WallFunction>,
    pub(super) offset: [isize; Q],
    /// Per edge class ([`Self::edge_class`]) and direction `k`: the index offset from a cell
    /// to its neighbour `p + c_k` (wrapped on periodic axes, in the ghost shell otherwise)
    /// and the mask of axes on which that neighbour lies in the ghost shell.
    pub(super) class_offsets: Vec<[(isize, u8); Q]>,
    pub(super) instruction_set: InstructionSet,
    pub(super) steps: u64,
}

/// Asks the kernel to back the populations `f` (allocated, not yet touched) with huge pages.
///
/// A step streams 19 or 27 arrays at once, each crossing a 4 KiB page every few rows; on
/// 2 MiB pages the 4 M-cell bench box steps 1.35 times faster (BENCHMARKS.md, "Huge
/// pages"). Linux backs a range with huge pages on first touch when asked with `madvise`
/// (transparent huge pages in `madvise` mode; `always` does it unasked); elsewhere, or when
/// the kernel declines, the lattice runs on ordinary pages.
fn advise_huge_pages(f: &mut Vec<f32>) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let bytes = f.capacity() * std::mem::size_of::<f32>();
        // Below a few huge pages there is nothing to gain.
        if bytes < 8 << 20 {
            return;
        }
        let start = f.as_mut_ptr() as usize;
        let end = start + bytes;
        let first = start.div_ceil(PAGE) * PAGE;
        if end > first {
            // SAFETY: the range lies inside `f`'s allocation, and MADV_HUGEPAGE changes how
            // its pages are backed, never their contents; a refusal is harmless.
            unsafe {
                libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = f;
}

impl<const Q: usize, V: VelocitySet<Q>> LatticeOf<Q, V> {
    /// A lattice over `domain` at rest density 1 and velocity `u0` everywhere.
    pub fn new(domain: &Domain, relax: Relaxation, u0: [f32; 3]) -> Result<Self> {
        domain.validate(Q)?;
        check_relaxation(&relax)?;
        let s = V::stencil();
        let n = domain.n;
        let p = [n[0] + 2, n[1] + 2, n[2] + 2];
        let cells = p[0] * p[1] * p[2];
        let stride = [1, p[0], p[0] * p[1]];
        let mut f = Vec::new();
        f.try_reserve_exact(Q * cells).map_err(|_| {
            Error::OutOfMemory(format!(
                "cannot allocate a lattice of {} x {} x {} cells ({} MB)",
                n[0],
                n[1],
                n[2],
                Q * cells * 4 / 1_000_000
            ))
        })?;
        advise_huge_pages(&mut f);
        let feq = equilibrium(s, 1.0, u0);
        for v in feq.iter() {
            f.extend(std::iter::repeat_n(*v, cells));
        }
        let mut offset = [0isize; Q];
        for i in 0..Q {
            let c = s.c[i];
            offset[i] = c[0] as isize
                + c[1] as isize * stride[1] as isize
                + c[2] as isize * stride[2] as isize;
        }
        let mut lattice = LatticeOf {
            set: std::marker::PhantomData,
            n,
            stride,
            cells,
            f,
            flag: vec![GHOST; cells],
            gathers: vec![false; cells],
            wall_kind: vec![WallKind::Away; cells],
            boundary: Boundary::new(domain.faces, n, &domain.inflow, u0),
            relax,
            wall_relax: None,
            force: None,
            wall: None,
            offset,
            class_offsets: Vec::new(),
            instruction_set: InstructionSet::from_env()?,
            steps: 0,
        };
        lattice.class_offsets = (0..64)
            .map(|class| lattice.class_offsets_of(class))
            .collect();
        lattice.boundary.links = (0..64).map(|class| lattice.links_of(class)).collect();
        lattice.set_flags(&domain.solid);
        // D3Q27 keeps the regularised collision at its walls: with TRT there the channel of
        // the law of the wall comes out 52 % slow, for a reason not yet found.
        if Q == 19 {
            lattice.set_wall_collision(Some(Collision::Trt));
        }
        Ok(lattice)
    }

    /// Cells along x, y, z (without the ghost shell).
    pub fn size(&self) -> [usize; 3] {
        self.n
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The relaxation in use.
    pub fn relaxation(&self) -> Relaxation {
        self.relax
    }

    /// The compiled step this lattice runs (chosen for the CPU when it was built).
    pub fn instruction_set(&self) -> InstructionSet {
        self.instruction_set
    }

    /// Sets a uniform body force per unit volume (lattice units), e.g. to drive a channel.
    pub fn set_body_force(&mut self, g: [f32; 3]) {
        self.force = if g == [0.0; 3] { None } else { Some(g) };
    }

    /// Padded index of interior cell `(x, y, z)` (0-based).
    pub(super) fn idx(&self, x: usize, y: usize, z: usize) -> usize {
        (x + 1) + self.stride[1] * (y + 1) + self.stride[2] * (z + 1)
    }

    pub(super) fn pidx(&self, p: [usize; 3]) -> usize {
        p[0] + self.stride[1] * p[1] + self.stride[2] * p[2]
    }

    /// Advances the lattice by one time step; returns what the solid cells received.
    pub fn step(&mut self) -> StepTally {
        let odd = self.steps % 2 == 1;
        let [_, ny, nz] = self.n;
        let populations = Shared(self.f.as_mut_ptr());
        let face_writes = self.boundary.writes();
        let this = &*self;
        let tallies: Vec<StepTally> = (0..ny * nz)
            .into_par_iter()
            .with_min_len(8)
            .map(|r| {
                let (y, z) = (r % ny + 1, r / ny + 1);
                match this.instruction_set {
                    // SAFETY: `populations` and `face_writes` are this lattice's, held mutably by `step` for
                    // the whole parallel loop, and each row is handed to one thread once.
                    InstructionSet::Baseline => unsafe {
                        this.row::<false>(populations, face_writes, y, z, odd)
                    },
                    // SAFETY: as above; `instruction_set` is `InstructionSet::from_env`'s
                    // choice, which is this one only where the CPU has AVX2 and FMA
                    // (`InstructionSet::fastest`).
                    #[cfg(target_arch = "x86_64")]
                    InstructionSet::Avx2Fma => unsafe {
                        this.row_avx2(populations, face_writes, y, z, odd)
                    },
                }
            })
            .collect();
        self.steps += 1;
        let mut total = StepTally::default();
        tallies.iter().for_each(|t| total.add(t));
        total
    }

    /// Density and velocity of interior cell `(x, y, z)` after the last step, or `None` for a
    /// solid cell. Exact after an even step (odd `steps()`); after an odd step it is the
    /// moment of the populations about to collide.
    pub fn moments(&self, x: usize, y: usize, z: usize) -> Option<(f32, [f32; 3])> {
        let n = self.idx(x, y, z);
        if self.flag[n] != FLUID {
            return None;
        }
        let s = V::stencil();
        let fin = if self.steps % 2 == 1 {
            let mut post = [0.0f32; Q];
            for i in 0..Q {
                post[i] = self.f[s.opp[i] * self.cells + n];
            }
            post
        } else {
            // SAFETY: this lattice's populations, which `&self` keeps unchanged; the cell is
            // inside the box.
            unsafe {
                self.gather(
                    self.f.as_ptr(),
                    [x + 1, y + 1, z + 1],
                    false,
                    &mut StepTally::default(),
                )
            }
        };
        let (rho, j) = super::collide::moments(s, &fin);
        // After collision the momentum holds the whole body force; before it, none of it.
        let g = self.force.unwrap_or([0.0; 3]);
        let sign = if self.steps % 2 == 1 { -0.5 } else { 0.5 };
        Some((
            rho,
            [
                (j[0] + sign * g[0]) / rho,
                (j[1] + sign * g[1]) / rho,
                (j[2] + sign * g[2]) / rho,
            ],
        ))
    }

    /// Smallest and largest density and largest speed over the fluid cells (lattice units);
    /// NaN anywhere makes the density range NaN.
    pub fn health(&self) -> (f32, f32, f32) {
        let [nx, ny, nz] = self.n;
        (0..nz)
            .into_par_iter()
            .map(|z| {
                let mut h = (f32::INFINITY, f32::NEG_INFINITY, 0.0f32);
                for y in 0..ny {
                    for x in 0..nx {
                        if let Some((rho, u)) = self.moments(x, y, z) {
                            if !rho.is_finite() || !u.iter().all(|v| v.is_finite()) {
                                return (f32::NAN, f32::NAN, f32::NAN);
                            }
                            h.0 = h.0.min(rho);
                            h.1 = h.1.max(rho);
                            h.2 = h.2.max((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt());
                        }
                    }
                }
                h
            })
            .reduce(
                || (f32::INFINITY, f32::NEG_INFINITY, 0.0),
                |a, b| {
                    if a.0.is_nan() || b.0.is_nan() {
                        (f32::NAN, f32::NAN, f32::NAN)
                    } else {
                        (a.0.min(b.0), a.1.max(b.1), a.2.max(b.2))
                    }
                },
            )
    }

    /// Replaces the solid mask (interior `[z][y][x]`), keeping the flow: cells that turn fluid
    /// start at the equilibrium of their fluid neighbours' mean density and velocity. After
    /// any number of steps: after an even number each cell holds what arrived (streamed), and
    /// the neighbours of a new fluid cell also receive what the vanished wall would have
    /// returned; after an odd number each cell holds what it sends next (collided), which a
    /// new fluid cell sends at its equilibrium and a new solid cell's neighbours bounce back
    /// from their own slots. Returns the number of cells that changed.
    pub fn set_solid(&mut self, solid: &[bool]) -> Result<usize> {
        let [nx, ny, nz] = self.n;
        if solid.len() != nx * ny * nz {
            return Err(Error::invalid("solid mask size does not match the lattice"));
        }
        let collided = self.steps % 2 == 1;
        let s = V::stencil();
        let mut opened = Vec::new();
        let mut changed = 0;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let n = self.idx(x, y, z);
                    let was = self.flag[n] == SOLID;
                    let now = solid[x + nx * (y + ny * z)];
                    if was != now {
                        changed += 1;
                        if was {
                            opened.push([x + 1, y + 1, z + 1]);
                        }
                    }
                }
            }
        }
        // Neighbour means with the old flags, before anything is written.
        let mut starts = Vec::with_capacity(opened.len());
        for &p in &opened {
            let (mut rho, mut u, mut count) = (0.0f32, [0.0f32; 3], 0);
            for k in 1..Q {
                let (q, out) = self.neighbour(p, s.c[k], 1);
                let qi = self.pidx(q);
                if out == 0 && self.flag[qi] == FLUID {
                    let fin = if collided {
                        std::array::from_fn(|i| self.f[s.opp[i] * self.cells + qi])
                    } else {
                        // SAFETY: this lattice's populations, not written until the means
                        // are taken; `q` is inside the box (`out == 0`).
                        unsafe { self.gather(self.f.as_ptr(), q, false, &mut StepTally::default()) }
                    };
                    let (r, j) = super::collide::moments(s, &fin);
                    rho += r;
                    for a in 0..3 {
                        u[a] += j[a] / r;
                    }
                    count += 1;
                }
            }
            starts.push(if count > 0 {
                let c = count as f32;
                (rho / c, [u[0] / c, u[1] / c, u[2] / c])
            } else {
                (1.0, [0.0; 3])
            });
        }
        if !collided {
            for &p in &opened {
                let n = self.pidx(p);
                for i in 1..Q {
                    let (q, out) = self.neighbour(p, s.c[i], 1);
                    let qi = self.pidx(q);
                    if out == 0 && self.flag[qi] == FLUID {
                        self.f[i * self.cells + qi] = self.f[s.opp[i] * self.cells + n];
                    }
                }
            }
        }
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let n = self.idx(x, y, z);
                    self.flag[n] = if solid[x + nx * (y + ny * z)] {
                        SOLID
                    } else {
                        FLUID
                    };
                }
            }
        }
        self.update_gathers();
        for (&p, &(rho, u)) in opened.iter().zip(&starts) {
            let feq = equilibrium(s, rho, u);
            let n = self.pidx(p);
            for i in 0..Q {
                if collided {
                    // What the new cell sends along i, read by its neighbours next step.
                    self.f[s.opp[i] * self.cells + n] = feq[i];
                    continue;
                }
                self.f[i * self.cells + n] = feq[i];
                let (t, _) = self.neighbour(p, s.c[i], 1);
                let ti = self.pidx(t);
                if self.flag[ti] != FLUID {
                    // What the new cell "sent" last step, for its first boundary reads.
                    self.f[i * self.cells + ti] = feq[i];
                }
            }
        }
        Ok(changed)
    }

    /// Sets every fluid cell to equilibrium at density 1 and velocity `u(x, y, z)`
    /// (interior, 0-based); restarts the step count.
    pub fn set_equilibrium(&mut self, u: &impl Fn(usize, usize, usize) -> [f32; 3]) {
        let [nx, ny, nz] = self.n;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let n = self.idx(x, y, z);
                    let feq = equilibrium(V::stencil(), 1.0, u(x, y, z));
                    for (i, v) in feq.iter().enumerate() {
                        self.f[i * self.cells + n] = *v;
                    }
                }
            }
        }
        self.steps = 0;
    }

    /// Bytes of memory held per cell of the box (ghost shell included in the count of cells).
    pub fn bytes_per_cell(&self) -> f64 {
        let bytes = self.f.capacity() * 4
            + self.flag.capacity()
            + self.gathers.capacity()
            + self.wall_kind.capacity()
            + self.boundary.bytes();
        let interior = (self.n[0] * self.n[1] * self.n[2]) as f64;
        bytes as f64 / interior
    }
}

fn check_relaxation(r: &Relaxation) -> Result<()> {
    if !(r.tau.is_finite() && r.tau > 0.5) {
        return Err(Error::invalid(format!(
            "relaxation time must be above 1/2 (viscosity > 0), got {}",
            r.tau
        )));
    }
    if !(r.smagorinsky.is_finite() && (0.0..=1.0).contains(&r.smagorinsky)) {
        return Err(Error::invalid("smagorinsky constant must be within 0..1"));
    }
    if !(r.magic.is_finite() && r.magic > 0.0) {
        return Err(Error::invalid("TRT magic parameter must be positive"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::boundary::Face;
    use super::super::stencil::SetQ19;
    use super::*;

    /// A small tunnel: inlet, outlet, slip sides, a solid block in the stream.
    fn tunnel(kernel: InstructionSet) -> LatticeOf<19, SetQ19> {
        let n = [24, 12, 12];
        let mut d = Domain::periodic(n);
        d.faces = [
            Face::Inlet,
            Face::Outlet,
            Face::Slip,
            Face::Slip,
            Face::Wall([0.0; 3]),
            Face::Slip,
        ];
        d.set_uniform_inflow([0.05, 0.0, 0.0]);
        for z in 0..5 {
            for y in 4..8 {
                for x in 8..12 {
                    d.solid[x + n[0] * (y + n[1] * z)] = true;
                }
            }
        }
        let mut c =
            LatticeOf::new(&d, Relaxation::for_viscosity(2e-3, 0.16), [0.05, 0.0, 0.0]).unwrap();
        c.instruction_set = kernel;
        c
    }

    fn run(kernel: InstructionSet, threads: usize) -> (Vec<u32>, Vec<u64>) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut c = tunnel(kernel);
        let mut force = Vec::new();
        pool.install(|| {
            for _ in 0..60 {
                force.push(c.step().force[0].to_bits());
            }
        });
        (c.f.iter().map(|v| v.to_bits()).collect(), force)
    }

    /// A periodic box with a body that crosses the y and z faces: the cells on those faces
    /// that see only fluid after wrap-around take the bulk path (its wrapped offsets), and
    /// give the bits of the gathered path.
    #[test]
    fn periodic_face_cells_take_the_bulk_path_with_the_gathered_bits() {
        let n = [20, 9, 10];
        let mut d = Domain::periodic(n);
        for (x, y, z) in [(5, 0, 0), (6, 8, 0), (7, 8, 9), (12, 4, 9), (13, 0, 5)] {
            d.solid[x + n[0] * (y + n[1] * z)] = true;
        }
        let relax = Relaxation::for_viscosity(5e-3, 0.16);
        for k in kernels() {
            let mut fast = LatticeOf::<19, SetQ19>::new(&d, relax, [0.04, -0.02, 0.01]).unwrap();
            fast.instruction_set = k;
            fast.set_body_force([1e-5, 0.0, 2e-6]);
            let mut general = fast.clone();
            let face_bulk = (0..n[2])
                .flat_map(|z| (0..n[1]).map(move |y| (y, z)))
                .filter(|&(y, z)| y == 0 || y == n[1] - 1 || z == 0 || z == n[2] - 1)
                .flat_map(|(y, z)| (0..n[0]).map(move |x| (x, y, z)))
                .filter(|&(x, y, z)| {
                    !fast.gathers[fast.idx(x, y, z)] && fast.flag[fast.idx(x, y, z)] == FLUID
                })
                .count();
            assert!(face_bulk > 100, "{face_bulk} face cells on the bulk path");
            // Cells next to the body across a face see it after wrap-around.
            assert!(fast.gathers[fast.idx(6, 0, 0)] && fast.gathers[fast.idx(12, 4, 0)]);
            for (i, gathers) in general.gathers.iter_mut().enumerate() {
                *gathers = general.flag[i] == FLUID;
            }
            for step in 0..12 {
                let (a, b) = (fast.step(), general.step());
                assert_eq!(a, b, "{k} step {step}");
            }
            assert!(fast
                .f
                .iter()
                .zip(&general.f)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }

    /// Total mass of the fluid cells, from their moments.
    fn mass<const Q: usize, V: VelocitySet<Q>>(c: &LatticeOf<Q, V>) -> f64 {
        let [nx, ny, nz] = c.n;
        let cells =
            (0..nz).flat_map(|z| (0..ny).flat_map(move |y| (0..nx).map(move |x| (x, y, z))));
        cells
            .filter_map(|(x, y, z)| c.moments(x, y, z))
            .map(|(rho, _)| rho as f64)
            .sum()
    }

    /// Relative change of the mass of a box closed by slip faces on every side over 40 steps
    /// of a flow that varies from cell to cell.
    fn slip_box_mass_drift<const Q: usize, V: VelocitySet<Q>>() -> f64 {
        let mut d = Domain::periodic([7, 6, 5]);
        d.faces = [Face::Slip; 6];
        let relax = Relaxation::for_viscosity(0.02, 0.0);
        let mut c = LatticeOf::<Q, V>::new(&d, relax, [0.0; 3]).unwrap();
        c.set_equilibrium(&|x, y, z| {
            let (x, y, z) = (x as f32, y as f32, z as f32);
            [
                0.05 * (x + 2.0 * y).sin(),
                0.04 * (y * z + x).cos(),
                0.03 * (x * z - y).sin(),
            ]
        });
        // The first step reads the faces' ghosts, which hold the state before
        // `set_equilibrium`; the count starts after it.
        c.step();
        c.step();
        let before = mass(&c);
        for _ in 0..40 {
            c.step();
        }
        (mass(&c) - before).abs() / before
    }

    /// Every population that leaves through a slip face comes back through it exactly once,
    /// at the edges and corners where two or three faces meet too, so a closed box keeps its
    /// mass to float rounding. (Reflected from the cell itself, an edge cell handed one
    /// population to three links and two to none.)
    #[test]
    fn a_box_closed_by_slip_faces_keeps_its_mass() {
        let q19 = slip_box_mass_drift::<19, SetQ19>();
        let q27 = slip_box_mass_drift::<27, super::super::stencil::SetQ27>();
        assert!(
            q19 < 1e-6 && q27 < 1e-6,
            "mass drift D3Q19 {q19:e}, D3Q27 {q27:e}"
        );
    }

    /// After an odd number of steps the mask can change too: a uniform stream in a periodic
    /// box stays uniform when a block turns solid and back to fluid there, since the
    /// reopened cells send their neighbours' equilibrium, which is the stream's. (After an
    /// even number the neighbours first receive what the vanished wall would have returned.)
    #[test]
    fn a_block_closed_and_reopened_after_an_odd_step_leaves_a_uniform_stream_alone() {
        let n = [12, 8, 6];
        let u0 = [0.05, 0.01, -0.02];
        let mut block = vec![false; n[0] * n[1] * n[2]];
        for (x, y, z) in [(4, 3, 2), (5, 3, 2), (5, 4, 2), (5, 4, 3)] {
            block[x + n[0] * (y + n[1] * z)] = true;
        }
        let open = vec![false; block.len()];
        for before in [1, 3] {
            let d = Domain::periodic(n);
            let relax = Relaxation::for_viscosity(0.01, 0.16);
            let mut c = LatticeOf::<19, SetQ19>::new(&d, relax, u0).unwrap();
            for _ in 0..before {
                c.step();
            }
            assert_eq!(c.set_solid(&block).unwrap(), 4);
            assert_eq!(c.set_solid(&open).unwrap(), 4);
            for _ in 0..3 {
                c.step();
            }
            for (x, y, z) in [(5, 4, 2), (6, 4, 2), (0, 0, 0)] {
                let (rho, u) = c.moments(x, y, z).unwrap();
                assert!((rho - 1.0).abs() < 1e-5, "{before} steps: density {rho}");
                for a in 0..3 {
                    assert!((u[a] - u0[a]).abs() < 1e-5, "{before} steps: {u:?}");
                }
            }
        }
    }

    fn kernels() -> Vec<InstructionSet> {
        let mut k = vec![InstructionSet::Baseline];
        if InstructionSet::fastest() != InstructionSet::Baseline {
            k.push(InstructionSet::fastest());
        }
        k
    }

    #[test]
    fn every_kernel_gives_the_same_bits_for_any_thread_count() {
        for k in kernels() {
            assert_eq!(run(k, 1), run(k, 2), "{k}");
        }
    }

    /// The AVX2 + FMA kernel rounds differently, no more: after 60 steps of a flow around a
    /// block every population agrees with the baseline kernel's to float precision.
    #[test]
    fn kernels_agree_to_rounding() {
        let ks = kernels();
        if ks.len() < 2 {
            eprintln!("only the baseline kernel runs on this CPU");
            return;
        }
        let (a, _) = run(ks[0], 2);
        let (b, _) = run(ks[1], 2);
        let mut worst = 0.0f32;
        let mut differ = 0;
        for (x, y) in a.iter().zip(&b) {
            let (x, y) = (f32::from_bits(*x), f32::from_bits(*y));
            worst = worst.max((x - y).abs());
            differ += usize::from(x != y);
        }
        assert!(worst < 1e-6, "largest difference {worst}");
        // FMA is really in use: some bits differ.
        assert!(differ > 0, "the two kernels gave identical bits");
    }
}
