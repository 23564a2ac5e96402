//! The row kernel of a time step: bulk cells `LANES` at a time through fixed offsets, boundary
//! cells gathered one by one into a batch that collides `LANES` at a time too. It is compiled
//! twice, for baseline x86-64 and with AVX2 and FMA ([`super::Kernel`]).

// Kernels index several per-direction arrays with one direction index.
#![allow(clippy::needless_range_loop)]

use super::collide::{collide_lanes, LANES};
use super::domain::Face;
use super::lattice::{Core, Shared, StepTally, FLUID};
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

impl<const Q: usize, V: VelocitySet<Q>> Core<Q, V> {
    /// [`Self::row`] compiled with AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn row_avx2(
        &self,
        fp: Shared<f32>,
        up: Shared<[f32; 3]>,
        y: usize,
        z: usize,
        odd: bool,
    ) -> StepTally {
        self.row::<true>(fp, up, y, z, odd)
    }

    /// One row of cells along x: bulk runs `LANES` cells at a time through fixed offsets;
    /// boundary cells and the ends of bulk runs shorter than `LANES` are gathered one by
    /// one into a batch that collides `LANES` at a time too.
    #[inline(always)]
    pub(super) fn row<const FMA: bool>(
        &self,
        fp: Shared<f32>,
        up: Shared<[f32; 3]>,
        y: usize,
        z: usize,
        odd: bool,
    ) -> StepTally {
        let mut tally = StepTally::default();
        let mut batch = Batch::<Q>::new();
        let nx = self.n[0];
        let base = self.pidx([0, y, z]);
        let mut x = 1;
        while x <= nx {
            let n = base + x;
            if self.flag[n] != FLUID {
                x += 1;
                continue;
            }
            if self.near[n] {
                self.push::<FMA>(&mut batch, fp, up, [x, y, z], odd, &mut tally);
                x += 1;
                continue;
            }
            let start = x;
            while x <= nx && self.flag[base + x] == FLUID && !self.near[base + x] {
                x += 1;
            }
            let done = self.bulk_run::<FMA>(fp, base + start, base + x, odd);
            for m in done - base..x {
                self.push::<FMA>(&mut batch, fp, up, [m, y, z], odd, &mut tally);
            }
        }
        self.flush::<FMA>(&mut batch, fp, up, odd);
        tally
    }

    /// Cells `[from, to)` of one row, all bulk fluid: fixed offsets, no boundary rules,
    /// `LANES` cells at a time. Returns where it stopped (fewer than `LANES` cells before
    /// `to`).
    #[inline(always)]
    pub(super) fn bulk_run<const FMA: bool>(
        &self,
        fp: Shared<f32>,
        from: usize,
        to: usize,
        odd: bool,
    ) -> usize {
        let s = V::stencil();
        let f = fp.0;
        let cells = self.cells;
        let mut n = from;
        while n + LANES <= to {
            let mut fc = [[0.0f32; LANES]; Q];
            // Each direction reads and writes LANES consecutive slots.
            unsafe {
                for i in 0..Q {
                    let src = if odd {
                        f.add(s.opp[i] * cells + (n as isize - self.offset[i]) as usize)
                    } else {
                        f.add(i * cells + n)
                    };
                    fc[i] = std::ptr::read_unaligned(src as *const [f32; LANES]);
                }
            }
            collide_lanes::<Q, LANES, FMA>(s, &mut fc, &self.relax, self.force);
            unsafe {
                for i in 0..Q {
                    let dst = if odd {
                        f.add(i * cells + (n as isize + self.offset[i]) as usize)
                    } else {
                        f.add(s.opp[i] * cells + n)
                    };
                    std::ptr::write_unaligned(dst as *mut [f32; LANES], fc[i]);
                }
            }
            n += LANES;
        }
        n
    }

    /// Gathers fluid cell `p` into `batch` (boundary rules applied), colliding the batch
    /// when it is full.
    #[inline(always)]
    pub(super) fn push<const FMA: bool>(
        &self,
        batch: &mut Batch<Q>,
        fp: Shared<f32>,
        up: Shared<[f32; 3]>,
        p: [usize; 3],
        odd: bool,
        tally: &mut StepTally,
    ) {
        let fin = self.gather(fp.0, p, odd, tally);
        let l = batch.len;
        for i in 0..Q {
            batch.f[i][l] = fin[i];
        }
        batch.cell[l] = p;
        batch.len += 1;
        if batch.len == LANES {
            self.flush::<FMA>(batch, fp, up, odd);
        }
    }

    /// Collides the cells in `batch` and sends their populations on; empties it. Each cell
    /// reads and writes only its own slots, so a cell's gather and scatter may be apart.
    #[inline(always)]
    pub(super) fn flush<const FMA: bool>(
        &self,
        batch: &mut Batch<Q>,
        fp: Shared<f32>,
        up: Shared<[f32; 3]>,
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
        let (_, u) =
            collide_lanes::<Q, LANES, FMA>(V::stencil(), &mut batch.f, &self.relax, self.force);
        for l in 0..len {
            let p = batch.cell[l];
            if p[0] == self.n[0] && self.faces[1] == Face::Outlet {
                // Only this cell reads or writes its outlet entry.
                unsafe {
                    *up.0.add((p[1] - 1) + self.n[1] * (p[2] - 1)) = [u[0][l], u[1][l], u[2][l]]
                };
            }
            let mut fc = [0.0f32; Q];
            for i in 0..Q {
                fc[i] = batch.f[i][l];
            }
            self.scatter(fp.0, p, &fc, odd);
        }
        batch.len = 0;
    }
}
