//! Streaming through a cell's links: the flags and edge classes of the box, which neighbour
//! each population comes from, and the two gathers. Cells next to a solid, a ghost or a face
//! take the general path (half-way and moving-wall bounce-back, specular reflection, inlet and
//! outlet equilibria); bulk cells take the straight path with fixed offsets.

use super::collide::dot;
use super::domain::Face;
use super::lattice::{Core, StepTally, FLUID, SOLID};
use super::stencil::{Stencil, VelocitySet};

/// Runs `body` once per moving direction `I = 1, 2, …` below `Q`, with `I` a constant
/// (`unroll_below!`).
macro_rules! each_direction {
    ($q:expr, $i:ident => $body:block) => {
        unroll_below!($q, $i, $body,
            1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26)
    };
}

/// Where the population entering a cell along one direction comes from, for every cell of
/// one edge class: the face rules depend only on the class and the direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Link {
    /// From the neighbour along the opposite direction, inside the box after wrapping on
    /// periodic axes: it streams from a fluid neighbour and bounces back from a solid one.
    Inside,
    /// Bounce-back on a wall, plus `6 w_i c_i·u` for the wall's velocity `u`.
    Wall(f32),
    /// Velocity bounce-back with the inflow velocity of the cell's inlet column.
    Inlet,
    /// The outlet's equilibrium at the cell's last velocity.
    Outlet,
    /// Specular reflection on slip faces ([`Mirror`]).
    Mirror(Mirror),
}

/// A population that reaches its cell off one or more slip faces: what the fluid cell
/// `from` cells away sent along `k` (the direction mirrored in those faces' normals) the
/// step before. That cell is the cell itself only when every axis of the direction leaves
/// through a slip face; otherwise it is the neighbour along the axes that stay inside, the
/// exact path of a half-way reflection. Reflecting from the cell itself there would be
/// simpler, but at an edge of two slip faces it hands one population to three links and
/// two to none: mass and momentum appear from nothing where the side meets the top, which
/// D3Q27's corner directions, carrying momentum along the stream, turn into a runaway
/// backflow. When that neighbour is solid, the population bounces back from it instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Mirror {
    /// The direction sent along, before the reflection.
    k: usize,
    /// Index offset from the cell to the sender.
    from: isize,
    /// Index offset from the cell to the ghost that holds the sender's population after
    /// an odd step (the sender's neighbour along `k`).
    ghost: isize,
}

impl<const Q: usize, V: VelocitySet<Q>> Core<Q, V> {
    /// The links of edge class `class` (every direction inside for a class no cell has).
    pub(super) fn links_of(&self, class: usize) -> [Link; Q] {
        let s = V::stencil();
        let reach = &self.reach[class];
        let mut links = [Link::Inside; Q];
        for i in 1..Q {
            // The source p − c_i is the neighbour along opp(i).
            let out = reach[s.opp[i]].1;
            if out == 0 {
                continue;
            }
            let mut wall = None;
            let (mut inlet, mut outlet, mut slip) = (false, false, 0usize);
            for a in 0..3 {
                if out & (1 << a) == 0 {
                    continue;
                }
                // Out below the first layer when c_i points up, above the last otherwise.
                match self.faces[2 * a + usize::from(s.c[i][a] < 0)] {
                    Face::Wall(u) => wall = Some(u),
                    Face::Inlet => inlet = true,
                    Face::Outlet => outlet = true,
                    Face::Slip => slip |= 1 << a,
                    Face::Periodic => unreachable!("periodic axes wrap"),
                }
            }
            links[i] = if let Some(u) = wall {
                Link::Wall(moving_wall(s, i, u))
            } else if inlet {
                Link::Inlet
            } else if outlet {
                Link::Outlet
            } else {
                Link::Mirror(self.mirror_of(class, i, slip))
            };
        }
        links
    }

    /// The reflection that brings direction `i` into the cells of edge class `class` off
    /// the slip faces of the axes in mask `slip` ([`Mirror`]).
    fn mirror_of(&self, class: usize, i: usize, slip: usize) -> Mirror {
        let s = V::stencil();
        let p = self.class_cell(class).expect("a class with cells");
        let k = self.mirror[slip][i];
        // Along the reflected axes the population returns to the layer it left from.
        let mut along = s.c[i];
        for (a, v) in along.iter_mut().enumerate() {
            if slip & (1 << a) != 0 {
                *v = 0;
            }
        }
        let (from, out) = self.neighbour(p, along, -1);
        debug_assert_eq!(out, 0, "the sender lies inside the box");
        let (ghost, _) = self.neighbour(from, s.c[k], 1);
        let at = self.pidx(p) as isize;
        Mirror {
            k,
            from: self.pidx(from) as isize - at,
            ghost: self.pidx(ghost) as isize - at,
        }
    }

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
        self.update_near();
    }

    /// A fluid cell is "near", and takes the gathered path, when any neighbour is not fluid
    /// after wrap-around on periodic axes (a solid cell, or the ghost shell of a face with a
    /// boundary rule), or when it lies on the first or last layer along x: the bulk path loads
    /// `LANES` consecutive cells along x, which cannot wrap. Cells on the y and z faces of a
    /// periodic box are bulk cells; the row kernel reaches their neighbours by the wrapped
    /// offsets of the row's edge class.
    pub(super) fn update_near(&mut self) {
        let [nx, ny, nz] = self.n;
        for z in 1..=nz {
            for y in 1..=ny {
                for x in 1..=nx {
                    let i = self.pidx([x, y, z]);
                    let mut near = x == 1 || x == nx;
                    if self.flag[i] == FLUID && !near {
                        let reach = &self.reach[self.edge_class([x, y, z])];
                        near = reach[1..].iter().any(|&(delta, out)| {
                            out != 0 || self.flag[(i as isize + delta) as usize] != FLUID
                        });
                    }
                    self.near[i] = near && self.flag[i] == FLUID;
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
                if self.faces[2 * a] == Face::Periodic {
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
    /// first layer, bit 1 on the last. All cells of one class reach their neighbours by the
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
    fn class_cell(&self, class: usize) -> Option<[usize; 3]> {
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
    pub(super) fn reach_of(&self, class: usize) -> [(isize, u8); Q] {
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

    /// What the cell at padded index `n` (neighbour offsets `reach`) sent along `k` in the
    /// previous step, on a step of parity `ODD`.
    ///
    /// # Safety
    /// As [`Self::gather`], for the cell at `n` with its edge class's `reach`.
    #[inline(always)]
    pub(super) unsafe fn sent<const ODD: bool>(
        &self,
        f: *const f32,
        n: usize,
        reach: &[(isize, u8); Q],
        k: usize,
    ) -> f32 {
        let slot = if ODD {
            V::stencil().opp[k] * self.cells + n
        } else {
            k * self.cells + (n as isize + reach[k].0) as usize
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

    /// [`Self::gather`] on a step of parity `ODD`, one statement per direction: with the
    /// direction and the parity constants, the stencil's entries fold into the code and
    /// only the face rule of the link and the neighbour's flag are left to branch on.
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
        let s = V::stencil();
        let n = self.pidx(p);
        if self.inner(p) {
            // SAFETY: the caller's contract, for a cell whose neighbours are all inside.
            return unsafe { self.gather_inner::<ODD>(f, n, tally) };
        }
        let class = self.edge_class(p);
        let (reach, links) = (&self.reach[class], &self.links[class]);
        let face_cell = (p[1] - 1) + self.n[1] * (p[2] - 1);
        let mut fin = [0.0f32; Q];
        // SAFETY: the rest population's slot of `p`, inside the box.
        fin[0] = unsafe { self.load(f, n) };
        each_direction!(Q, I => {
            let back = s.opp[I];
            fin[I] = match links[I] {
                Link::Inside => {
                    // The source p − c_i is the neighbour along opp(i).
                    let si = (n as isize + reach[back].0) as usize;
                    if self.flag[si] == FLUID {
                        let slot = if ODD { back * self.cells + si } else { I * self.cells + n };
                        // SAFETY: the slot the source left pointing at `p` (odd) or `p`'s own
                        // (even); the source is inside the box.
                        unsafe { self.load(f, slot) }
                    } else {
                        // Half-way bounce-back on a solid cell.
                        // SAFETY: the caller's contract.
                        let v = unsafe { self.sent::<ODD>(f, n, reach, back) };
                        tally.bounce(s, back, v);
                        v
                    }
                }
                // SAFETY: the caller's contract.
                Link::Wall(push) => unsafe { self.sent::<ODD>(f, n, reach, back) + push },
                Link::Inlet => {
                    // Velocity bounce-back: a wall moving at the inflow velocity, which
                    // pushes the inflow's mass and momentum in.
                    let u = self.inflow[face_cell];
                    // SAFETY: the caller's contract.
                    let sent = unsafe { self.sent::<ODD>(f, n, reach, back) };
                    sent + moving_wall(s, I, u)
                }
                Link::Outlet => {
                    // Equilibrium at density 1 with the cell's own last velocity
                    // (zero-gradient velocity, fixed pressure). Anti-bounce-back was tried
                    // and is unstable at the low viscosities of the tunnel. No backflow: a
                    // wake vortex that reaches the outlet would otherwise pull air in
                    // through it and the run diverges.
                    // Read through the pointer, not a reference to the whole vector: during a
                    // step other threads write the other cells' entries.
                    // SAFETY: `p` lies on the x+ face, so `face_cell` is below `ny · nz`,
                    // and only `p`'s own collision writes its entry.
                    let mut u = unsafe { *self.outlet_u.as_ptr().add(face_cell) };
                    u[0] = u[0].max(0.0);
                    equilibrium_one(s, I, u)
                }
                Link::Mirror(m) => {
                    let from = (n as isize + m.from) as usize;
                    if self.flag[from] == FLUID {
                        let slot = if ODD {
                            s.opp[m.k] * self.cells + from
                        } else {
                            m.k * self.cells + (n as isize + m.ghost) as usize
                        };
                        // SAFETY: the sender's slot (odd) or its ghost neighbour's (even),
                        // both inside the padded box; the AA pattern gives either to `p`
                        // alone at this step, the reflection being its only reader.
                        unsafe { self.load(f, slot) }
                    } else {
                        // Nothing comes off the face from a solid cell: the population
                        // this cell sent towards it bounces back from it, as if the solid
                        // were in the way.
                        // SAFETY: the caller's contract.
                        let v = unsafe { self.sent::<ODD>(f, n, reach, back) };
                        tally.bounce(s, back, v);
                        v
                    }
                }
            };
        });
        fin
    }

    /// Whether every neighbour of `p` (padded coordinates) lies inside the box, so that the
    /// fixed offsets reach it without wrapping or a face rule.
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
            }
        });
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
                let reach = &self.reach[self.edge_class(p)];
                for i in 0..Q {
                    *f.add(i * self.cells + (n as isize + reach[i].0) as usize) = fc[i];
                }
            } else {
                for i in 0..Q {
                    *f.add(s.opp[i] * self.cells + n) = fc[i];
                }
            }
        }
    }
}

/// What a wall moving at `u` adds to the population it bounces back into direction `i`:
/// `6 w_i c_i·u`.
#[inline(always)]
fn moving_wall<const Q: usize>(s: &Stencil<Q>, i: usize, u: [f32; 3]) -> f32 {
    6.0 * s.w[i] * dot(s.c[i], u)
}

#[inline(always)]
fn equilibrium_one<const Q: usize>(s: &Stencil<Q>, i: usize, u: [f32; 3]) -> f32 {
    let cu = 3.0 * dot(s.c[i], u);
    let usq = 1.5 * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    s.w[i] * (1.0 + cu + 0.5 * cu * cu - usq)
}
