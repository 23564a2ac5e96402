//! Streaming through a cell's links: the flags and edge classes of the box, the offsets by
//! which each class reaches its neighbours, and the gathers and the scatter of one cell.
//! Cells next to a face or a periodic wrap take the face rules of `boundary.rs`; cells whose
//! neighbours all lie inside take the straight path here (streaming, half-way bounce-back on
//! solid cells); bulk cells, the row kernel's fixed offsets (`bulk.rs`).

use super::lattice::{LatticeOf, StepTally, FLUID, SOLID};
use super::stencil::VelocitySet;
use super::wall_kind::WallKind;

impl<const Q: usize, V: VelocitySet<Q>> LatticeOf<Q, V> {
    pub(super) fn set_flags(&mut self, solid: &[bool]) {
        let [nx, ny, nz] = self.n;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let i = self.idx(x, y, z);
                    self.flag[i] = if solid[x + nx * (y + ny * z)] {
                        SOLID
                    } else {
                        FLUID
                    };
                }
            }
        }
        self.update_gathers();
    }

    /// A fluid cell takes the gathered path (its `gathers` flag) when any neighbour is not fluid
    /// after wrap-around on periodic axes (a solid cell, or the ghost shell of a face with a
    /// boundary rule), or when it lies on the first or last layer along x: the bulk path loads
    /// `LANES` consecutive cells along x, which cannot wrap. Cells on the y and z faces of a
    /// periodic box are bulk cells; the row kernel reaches their neighbours by the wrapped
    /// offsets of the row's edge class. A fluid cell with a solid neighbour gets its
    /// [`WallKind`].
    pub(super) fn update_gathers(&mut self) {
        let [nx, ny, nz] = self.n;
        for z in 1..=nz {
            for y in 1..=ny {
                for x in 1..=nx {
                    let i = self.pidx([x, y, z]);
                    let fluid = self.flag[i] == FLUID;
                    let offsets = &self.class_offsets[self.edge_class([x, y, z])];
                    let kind = if fluid {
                        WallKind::classify(V::stencil(), |k| {
                            let (delta, out) = offsets[k];
                            out == 0 && self.flag[(i as isize + delta) as usize] == SOLID
                        })
                    } else {
                        WallKind::Away
                    };
                    let gathered = fluid
                        && (x == 1
                            || x == nx
                            || offsets[1..].iter().any(|&(delta, out)| {
                                out != 0 || self.flag[(i as isize + delta) as usize] != FLUID
                            }));
                    self.gathers[i] = gathered;
                    self.wall_kind[i] = kind;
                }
            }
        }
    }

    /// `p + sign·c` in padded coordinates, wrapped on periodic axes, and the mask of axes
    /// on which it lies in the ghost shell.
    #[inline]
    pub(super) fn neighbour(&self, p: [usize; 3], c: [i32; 3], sign: i32) -> ([usize; 3], u8) {
        let mut q = [0usize; 3];
        let mut out = 0u8;
        for a in 0..3 {
            let mut v = p[a] as i64 + (sign * c[a]) as i64;
            let n = self.n[a] as i64;
            if v < 1 || v > n {
                if self.boundary.periodic(a) {
                    v = if v < 1 { v + n } else { v - n };
                } else {
                    out |= 1 << a;
                }
            }
            q[a] = v as usize;
        }
        (q, out)
    }

    /// Where padded coordinate `p` lies along each axis, two bits per axis: bit 0 on the
    /// first layer, bit 1 on the last. All cells of one class offsets their neighbours by the
    /// same offsets.
    #[inline(always)]
    pub(super) fn edge_class(&self, p: [usize; 3]) -> usize {
        let mut class = 0;
        for a in 0..3 {
            let bits = usize::from(p[a] == 1) | usize::from(p[a] == self.n[a]) << 1;
            class |= bits << (2 * a);
        }
        class
    }

    /// A cell of edge class `class` (padded coordinates), if the box has one.
    pub(super) fn class_cell(&self, class: usize) -> Option<[usize; 3]> {
        let mut p = [0usize; 3];
        for a in 0..3 {
            let n = self.n[a];
            p[a] = match (class >> (2 * a)) & 3 {
                0 if n >= 3 => 2,
                1 if n >= 2 => 1,
                2 if n >= 2 => n,
                3 if n == 1 => 1,
                _ => return None,
            };
        }
        debug_assert_eq!(self.edge_class(p), class);
        Some(p)
    }

    /// The offsets and ghost masks of edge class `class` (zeros for a class no cell of this
    /// box has).
    pub(super) fn class_offsets_of(&self, class: usize) -> [(isize, u8); Q] {
        let Some(p) = self.class_cell(class) else {
            return [(0, 0); Q];
        };
        let from = self.pidx(p) as isize;
        let mut r = [(0, 0); Q];
        for k in 0..Q {
            let (t, out) = self.neighbour(p, V::stencil().c[k], 1);
            r[k] = (self.pidx(t) as isize - from, out);
        }
        r
    }

    /// Population slot `slot` (`i · cells + cell`) of the populations at `f`.
    ///
    /// # Safety
    /// `f` points at `Q · cells` populations laid out as this lattice's, `slot` is below
    /// `Q · cells`, and no other thread writes that slot during the read.
    #[inline(always)]
    pub(super) unsafe fn load(&self, f: *const f32, slot: usize) -> f32 {
        debug_assert!(slot < Q * self.cells);
        // SAFETY: in bounds and not written concurrently (the caller's contract).
        unsafe { *f.add(slot) }
    }

    /// What the cell at padded index `n` (neighbour offsets `offsets`) sent along `k` in the
    /// previous step, on a step of parity `ODD`.
    ///
    /// # Safety
    /// As [`Self::gather`], for the cell at `n` with its edge class's `offsets`.
    #[inline(always)]
    pub(super) unsafe fn sent<const ODD: bool>(
        &self,
        f: *const f32,
        n: usize,
        offsets: &[(isize, u8); Q],
        k: usize,
    ) -> f32 {
        let slot = if ODD {
            V::stencil().opp[k] * self.cells + n
        } else {
            k * self.cells + (n as isize + offsets[k].0) as usize
        };
        // SAFETY: one of the cell's own slots or one of a neighbour's (ghost shell included)
        // that the AA pattern gives to this cell at this step: inside the padded box.
        unsafe { self.load(f, slot) }
    }

    /// The populations entering fluid cell `p` at this step, boundary rules applied; adds
    /// what solid cells took to `tally`.
    ///
    /// # Safety
    /// `f` points at this lattice's populations (`Q · cells` floats, or a copy laid out the
    /// same), valid for reads; `p` is a cell of the box in padded coordinates (`1..=n` along
    /// each axis); and during the call no other thread writes the slots the AA pattern gives
    /// `p` at a step of parity `odd` (its own and those its neighbours left pointing at it).
    pub(super) unsafe fn gather(
        &self,
        f: *const f32,
        p: [usize; 3],
        odd: bool,
        tally: &mut StepTally,
    ) -> [f32; Q] {
        debug_assert!((0..3).all(|a| (1..=self.n[a]).contains(&p[a])));
        // SAFETY: the caller's contract, passed on.
        unsafe {
            if odd {
                self.gather_parity::<true>(f, p, tally)
            } else {
                self.gather_parity::<false>(f, p, tally)
            }
        }
    }

    /// [`Self::gather`] on a step of parity `ODD`.
    ///
    /// # Safety
    /// As [`Self::gather`].
    #[inline(always)]
    unsafe fn gather_parity<const ODD: bool>(
        &self,
        f: *const f32,
        p: [usize; 3],
        tally: &mut StepTally,
    ) -> [f32; Q] {
        let n = self.pidx(p);
        // SAFETY: the caller's contract, passed on.
        unsafe {
            if self.inner(p) {
                self.gather_inner::<ODD>(f, n, tally)
            } else {
                self.gather_at_faces::<ODD>(f, p, n, tally)
            }
        }
    }

    /// Whether every neighbour of `p` (padded coordinates) lies inside the box, so that the
    /// fixed offsets offsets it without wrapping or a face rule.
    #[inline(always)]
    pub(super) fn inner(&self, p: [usize; 3]) -> bool {
        (0..3).all(|a| p[a] > 1 && p[a] < self.n[a])
    }

    /// [`Self::gather`] for a cell whose neighbours are all inside the box: fluid or solid
    /// cells only, reached by the fixed offsets.
    ///
    /// # Safety
    /// As [`Self::gather`], for the cell at padded index `n`, with [`Self::inner`] true.
    #[inline(always)]
    unsafe fn gather_inner<const ODD: bool>(
        &self,
        f: *const f32,
        n: usize,
        tally: &mut StepTally,
    ) -> [f32; Q] {
        let s = V::stencil();
        let cells = self.cells;
        let mut fin = [0.0f32; Q];
        let mut solid = 0u32;
        let before = tally.force[0];
        // SAFETY: the rest population's slot of the cell, inside the box.
        fin[0] = unsafe { self.load(f, n) };
        each_direction!(Q, I => {
            let si = (n as isize - self.offset[I]) as usize;
            // What arrives along i from a fluid neighbour, and (bounce-back) what this cell
            // sent towards a solid one along opp(i) last step, are the same two slots with
            // the roles of the parities swapped: one load from the slot the flag selects.
            let (own, from_src) = (I * cells + n, s.opp[I] * cells + si);
            let fluid = self.flag[si] == FLUID;
            // SAFETY: the cell's own slot or its neighbour's, inside the box since every
            // neighbour is; the AA pattern gives both to this cell at this step.
            let v = unsafe { self.load(f, if fluid == ODD { from_src } else { own }) };
            fin[I] = v;
            if !fluid {
                tally.bounce(s, s.opp[I], v);
                solid |= 1 << I;
            }
        });
        self.slip_at_walls(&mut fin, solid, tally);
        tally.book(self.wall_kind[n], before);
        fin
    }

    /// Writes the post-collision populations `fc` of fluid cell `p` to the slots the next
    /// step reads them from.
    ///
    /// # Safety
    /// `f` points at this lattice's populations (`Q · cells` floats), valid for writes; `p`
    /// is a cell of the box in padded coordinates; and during the call no other thread
    /// reads or writes the slots the AA pattern gives `p` at a step of parity `odd`.
    #[inline(always)]
    pub(super) unsafe fn scatter(&self, f: *mut f32, p: [usize; 3], fc: &[f32; Q], odd: bool) {
        let s = V::stencil();
        let n = self.pidx(p);
        debug_assert!((0..3).all(|a| (1..=self.n[a]).contains(&p[a])));
        // SAFETY: each slot is `p`'s own (even) or the one it leaves pointing at a neighbour
        // (odd, the ghost shell included): inside the padded box, and `p`'s alone at this
        // step (the caller's contract).
        unsafe {
            if odd && self.inner(p) {
                for i in 0..Q {
                    *f.add(i * self.cells + (n as isize + self.offset[i]) as usize) = fc[i];
                }
            } else if odd {
                let offsets = &self.class_offsets[self.edge_class(p)];
                for i in 0..Q {
                    *f.add(i * self.cells + (n as isize + offsets[i].0) as usize) = fc[i];
                }
            } else {
                for i in 0..Q {
                    *f.add(s.opp[i] * self.cells + n) = fc[i];
                }
            }
        }
    }
}
