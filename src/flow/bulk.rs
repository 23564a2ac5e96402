//! The row kernel of a time step: bulk cells `LANES` at a time through the row's offsets,
//! boundary cells gathered one by one into a batch that collides `LANES` at a time too. It is
//! compiled twice, for baseline x86-64 and with AVX2 and FMA ([`super::InstructionSet`]).

use super::boundary::FaceWrites;
use super::collide::{collide_lanes, Collision, Relaxation, Slots, LANES};
use super::lattice::{LatticeOf, Shared, StepTally, FLUID};
use super::stencil::VelocitySet;

/// Up to `LANES` cells gathered one by one to collide together: populations `f[i][lane]`
/// and each lane's padded coordinates.
pub(super) struct Batch<const Q: usize> {
    pub(super) f: [[f32; LANES]; Q],
    pub(super) cell: [[usize; 3]; LANES],
    pub(super) len: usize,
}

impl<const Q: usize> Batch<Q> {
    pub(super) fn new() -> Self {
        Batch {
            f: [[0.0; LANES]; Q],
            cell: [[0; 3]; LANES],
            len: 0,
        }
    }
}

/// The slots of `LANES` consecutive bulk cells of one row, from padded index `cell` on:
/// direction `i` is read at `f + read[i] + cell` and written at `f + write[i] + cell`, the
/// parity and the row's neighbour offsets folded into one offset per direction. The AA
/// pattern reads and writes each pair of opposite directions in the same two slots, which
/// [`Slots`] allows.
pub(super) struct RowSlots<const Q: usize> {
    read: [*mut f32; Q],
    write: [*mut f32; Q],
    cell: usize,
}

impl<const Q: usize> RowSlots<Q> {
    /// The slots of the bulk cells of a row in edge class `class` (offsets wrapped on the
    /// periodic faces the row lies on).
    ///
    /// # Safety
    /// `populations` points at `lattice`'s populations, and the slots are used only at bulk cells of a
    /// row of that class, which no other thread touches while they are (see [`Slots`]).
    unsafe fn new<V: VelocitySet<Q>>(
        lattice: &LatticeOf<Q, V>,
        populations: Shared<f32>,
        class: usize,
        odd: bool,
    ) -> Self {
        let s = V::stencil();
        let offsets = &lattice.class_offsets[class];
        let cells = lattice.cells as isize;
        let mut slots = RowSlots {
            read: [populations.0; Q],
            write: [populations.0; Q],
            cell: 0,
        };
        for i in 0..Q {
            let (own, opp) = (i as isize * cells, s.opp[i] as isize * cells);
            // Odd steps read from the neighbour at −c_i and write to the one at +c_i.
            let (read, write) = if odd {
                (opp + offsets[s.opp[i]].0, own + offsets[i].0)
            } else {
                (own, opp)
            };
            // Direction bases; only base + cell, inside the lattice, is dereferenced.
            slots.read[i] = populations.0.wrapping_offset(read);
            slots.write[i] = populations.0.wrapping_offset(write);
        }
        slots
    }
}

impl<const Q: usize> Slots<LANES> for RowSlots<Q> {
    #[inline(always)]
    fn load(&self, i: usize) -> [f32; LANES] {
        // SAFETY: bulk cells lie inside the box, and their neighbours by these offsets too.
        unsafe { std::ptr::read_unaligned(self.read[i].add(self.cell) as *const _) }
    }
    #[inline(always)]
    fn store(&mut self, i: usize, v: [f32; LANES]) {
        // SAFETY: as in `load`; no other cell of this step touches these slots.
        unsafe { std::ptr::write_unaligned(self.write[i].add(self.cell) as *mut _, v) }
    }
}

impl<const Q: usize, V: VelocitySet<Q>> LatticeOf<Q, V> {
    /// [`Self::row`] compiled with AVX2 and FMA.
    ///
    /// # Safety
    /// As [`Self::row`], on a CPU with AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn row_avx2(
        &self,
        populations: Shared<f32>,
        face_writes: FaceWrites,
        y: usize,
        z: usize,
        odd: bool,
    ) -> StepTally {
        // SAFETY: the caller's contract, passed on.
        unsafe { self.row::<true>(populations, face_writes, y, z, odd) }
    }

    /// The collision of the fluid cells next to a solid (`None`: the bulk's everywhere).
    /// A new D3Q19 lattice has TRT there (D3Q27 keeps the bulk's). The regularised bulk would move bounce-back walls with
    /// the cell's relaxation time, which the eddy viscosity of an under-resolved wall makes
    /// large; TRT's walls sit half-way for any τ. With the bulk regularised the walls are
    /// not exactly half-way (the next layer still matters), but on the car it takes most of
    /// TRT's effect: the F1 at one cell per voxel gives 1413 N regularised at the walls,
    /// 1176 N with TRT there and 1140 N with TRT everywhere (BENCHMARKS.md, "TRT next to
    /// the car").
    pub fn set_wall_collision(&mut self, collision: Option<Collision>) {
        self.wall_relax = collision
            .filter(|&c| c != self.relax.collision)
            .map(|c| self.relax.with(c));
    }

    /// One row of cells along x: bulk runs `LANES` cells at a time through fixed offsets;
    /// boundary cells and the ends of bulk runs shorter than `LANES` are gathered one by
    /// one into a batch that collides `LANES` at a time too.
    ///
    /// # Safety
    /// `populations` points at this lattice's populations and `face_writes` at its face records, valid
    /// for reads and writes; `(y, z)` is a row of the box (padded coordinates); and while
    /// the call runs, other threads touch these only through other rows of the same step
    /// (which the AA pattern keeps off this row's slots). With `FMA` the CPU must have AVX2
    /// and FMA.
    #[inline(always)]
    pub(super) unsafe fn row<const FMA: bool>(
        &self,
        populations: Shared<f32>,
        face_writes: FaceWrites,
        y: usize,
        z: usize,
        odd: bool,
    ) -> StepTally {
        let mut tally = StepTally::default();
        let mut batch = Batch::<Q>::new();
        // Cells next to a solid collide apart when they have a collision of their own.
        let mut wall_batch = Batch::<Q>::new();
        let wall_relax = self.wall_relax.as_ref();
        let nx = self.n[0];
        let base = self.pidx([0, y, z]);
        // Bulk cells lie off the x faces, so their offsets are those of the row's y and z
        // position: wrapped on a periodic face, the plain offsets inside the box.
        // SAFETY: `populations` is this lattice's populations (the caller's contract).
        let mut slots =
            unsafe { RowSlots::new(self, populations, self.edge_class([2, y, z]) & !3, odd) };
        let mut x = 1;
        while x <= nx {
            let n = base + x;
            if self.flag[n] != FLUID {
                x += 1;
                continue;
            }
            if self.gathers[n] {
                let (into, relax) = match wall_relax {
                    Some(w) if self.wall_kind[n].at_wall() => (&mut wall_batch, w),
                    _ => (&mut batch, &self.relax),
                };
                // SAFETY: a fluid cell of this row (the caller's contract).
                unsafe {
                    self.push::<FMA>(
                        into,
                        relax,
                        populations,
                        face_writes,
                        [x, y, z],
                        odd,
                        &mut tally,
                    )
                };
                x += 1;
                continue;
            }
            let start = x;
            x = self.bulk_end(base, x);
            let done = self.bulk_run::<FMA>(&mut slots, base + start, base + x);
            for m in done - base..x {
                // SAFETY: as above.
                unsafe {
                    self.push::<FMA>(
                        &mut batch,
                        &self.relax,
                        populations,
                        face_writes,
                        [m, y, z],
                        odd,
                        &mut tally,
                    )
                };
            }
        }
        // SAFETY: the batches hold fluid cells of this row.
        unsafe {
            self.flush::<FMA>(&mut batch, &self.relax, populations, face_writes, odd);
            if let Some(w) = wall_relax {
                self.flush::<FMA>(&mut wall_batch, w, populations, face_writes, odd);
            }
        }
        tally
    }

    /// The first cell from `x` on along the row at padded index `base` that is not bulk
    /// fluid (or `nx + 1`), looking at 8 cells at once while all of them are.
    #[inline(always)]
    fn bulk_end(&self, base: usize, mut x: usize) -> usize {
        let nx = self.n[0];
        // SAFETY: `bool` is one byte, 0 or 1.
        let gathers: &[u8] =
            unsafe { std::slice::from_raw_parts(self.gathers.as_ptr().cast(), self.gathers.len()) };
        while x + 8 <= nx + 1 {
            let at = base + x..base + x + 8;
            let flags = u64::from_ne_bytes(self.flag[at.clone()].try_into().expect("8 bytes"));
            let gathered = u64::from_ne_bytes(gathers[at].try_into().expect("8 bytes"));
            // FLUID is 0 and bulk cells are not gathered: all 16 bytes 0.
            if flags | gathered != 0 {
                break;
            }
            x += 8;
        }
        while x <= nx && self.flag[base + x] == FLUID && !self.gathers[base + x] {
            x += 1;
        }
        x
    }

    /// Cells `[from, to)` of one row, all bulk fluid, `LANES` at a time, through the row's
    /// slot offsets `slots` ([`RowSlots`]). Returns where it stopped (fewer than `LANES`
    /// cells before `to`).
    #[inline(always)]
    pub(super) fn bulk_run<const FMA: bool>(
        &self,
        slots: &mut RowSlots<Q>,
        from: usize,
        to: usize,
    ) -> usize {
        let mut n = from;
        while n + LANES <= to {
            slots.cell = n;
            collide_lanes::<Q, V, LANES, FMA>(slots, &self.relax, self.force);
            n += LANES;
        }
        n
    }

    /// Gathers fluid cell `p` into `batch` (boundary rules applied), colliding the batch
    /// with `relax` when it is full.
    ///
    /// # Safety
    /// As [`Self::row`], with `p` and the cells in `batch` fluid cells of the row.
    #[inline(always)]
    pub(super) unsafe fn push<const FMA: bool>(
        &self,
        batch: &mut Batch<Q>,
        relax: &Relaxation,
        populations: Shared<f32>,
        face_writes: FaceWrites,
        p: [usize; 3],
        odd: bool,
        tally: &mut StepTally,
    ) {
        // SAFETY: `p` is a cell of this row, whose slots no other thread touches now.
        let fin = unsafe { self.gather(populations.0, p, odd, tally) };
        let l = batch.len;
        for i in 0..Q {
            batch.f[i][l] = fin[i];
        }
        batch.cell[l] = p;
        batch.len += 1;
        if batch.len == LANES {
            // SAFETY: the caller's contract, passed on.
            unsafe { self.flush::<FMA>(batch, relax, populations, face_writes, odd) };
        }
    }

    /// Collides the cells in `batch` with `relax` and sends their populations on; empties it. Each cell
    /// reads and writes only its own slots, so a cell's gather and scatter may be apart.
    ///
    /// # Safety
    /// As [`Self::push`].
    #[inline(always)]
    pub(super) unsafe fn flush<const FMA: bool>(
        &self,
        batch: &mut Batch<Q>,
        relax: &Relaxation,
        populations: Shared<f32>,
        face_writes: FaceWrites,
        odd: bool,
    ) {
        let len = batch.len;
        if len == 0 {
            return;
        }
        // Unused lanes repeat the first cell, so they compute nothing out of range.
        for i in 0..Q {
            let v = batch.f[i][0];
            for l in len..LANES {
                batch.f[i][l] = v;
            }
        }
        let (_, u) = collide_lanes::<Q, V, LANES, FMA>(&mut batch.f, relax, self.force);
        for l in 0..len {
            let p = batch.cell[l];
            // SAFETY: `face_writes` is this lattice's (the caller's contract), `p` a cell of this row.
            unsafe { face_writes.after_collision(p, [u[0][l], u[1][l], u[2][l]]) };
            let mut fc = [0.0f32; Q];
            for i in 0..Q {
                fc[i] = batch.f[i][l];
            }
            // SAFETY: `p` is a cell of this row, whose slots no other thread touches now.
            unsafe { self.scatter(populations.0, p, &fc, odd) };
        }
        batch.len = 0;
    }
}
