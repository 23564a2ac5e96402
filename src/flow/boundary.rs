//! The face rules of the box: what each face does to the populations that would enter
//! through it, in one place.
//!
//! A rule is a [`Face`] variant and its arms in this file:
//! - where it may stand and what settings it accepts ([`check_faces`]);
//! - the [`Link`] it gives a direction that leaves the box through it, resolved once per edge
//!   class and direction ([`Face::precedence`] decides at edges and corners, where a
//!   direction leaves through two or three faces at once);
//! - the population that link brings in at each step (the arms of `gather_at_faces`);
//! - the state it keeps ([`Boundary`]) and what it records of a cell after the collision
//!   ([`FaceWrites`]).
//!
//! Links that stay inside the box (streaming from a fluid neighbour, half-way bounce-back
//! from a solid one) are handled here too for the cells next to a face; cells away from the
//! faces take the straight paths of `links.rs`.

use super::collide::dot;
use super::lattice::{LatticeOf, Shared, StepTally, FLUID};
use super::stencil::{Stencil, VelocitySet};
use crate::{Error, Result};

/// What one face of the box does to the populations that would enter through it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Face {
    /// Wraps around to the opposite face (both faces of the axis must be periodic).
    Periodic,
    /// Velocity inlet: velocity bounce-back, a wall moving at the inflow velocity of its cell
    /// ([`super::Domain::inflow`]) that pushes the inflow's mass and momentum in. Only the x−
    /// face.
    Inlet,
    /// Pressure outlet: entering populations are at equilibrium with density 1 and the
    /// velocity the cell had one step before (a zero-gradient velocity), its part against the
    /// stream (−x) cut off (no backflow). On the x+ face it lets the air out; on a face along
    /// the stream it is an open far field at the free stream's pressure, which air may cross
    /// both ways. Any face but x−.
    Outlet,
    /// Free-slip wall: populations are mirrored in the wall's normal (specular reflection).
    Slip,
    /// No-slip wall moving at the given velocity (cells/step), half-way bounce-back. A
    /// velocity with a part normal to the face makes it a velocity boundary that lets air in
    /// (or out) at that speed, like the inlet (the yawed tunnel's sides).
    Wall([f32; 3]),
}

impl Face {
    /// Which rule decides a population that leaves the box through several faces at once,
    /// at an edge or a corner: the one of highest precedence, the later axis among equals.
    /// Walls come first, then the inlet and the outlet; a population that leaves through
    /// slip faces only is reflected off all of them.
    fn precedence(self) -> u8 {
        match self {
            Face::Wall(_) => 3,
            Face::Inlet => 2,
            Face::Outlet => 1,
            Face::Slip => 0,
            Face::Periodic => unreachable!("periodic axes wrap"),
        }
    }
}

/// `Err` unless the six faces `[x−, x+, y−, y+, z−, z+]` make sense together: periodic
/// faces in opposite pairs, each rule on a face it may stand on, with settings in range.
pub(super) fn check_faces(faces: &[Face; 6]) -> Result<()> {
    for axis in 0..3 {
        let (lo, hi) = (faces[2 * axis], faces[2 * axis + 1]);
        if (lo == Face::Periodic) != (hi == Face::Periodic) {
            return Err(Error::invalid(format!(
                "axis {axis}: a periodic face needs a periodic opposite face"
            )));
        }
    }
    for (i, face) in faces.iter().enumerate() {
        match face {
            Face::Inlet if i != 0 => {
                return Err(Error::invalid("only the x− face can be an inlet"))
            }
            Face::Outlet if i == 0 => {
                return Err(Error::invalid("the x− face cannot be an outlet"))
            }
            Face::Wall(u) if u.iter().any(|v| !v.is_finite() || v.abs() > 0.4) => {
                return Err(Error::invalid(
                    "wall speed must be finite and below 0.4 cells/step",
                ))
            }
            _ => {}
        }
    }
    Ok(())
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
    /// The outlet's equilibrium at the cell's last velocity, through face `.0` (0..6:
    /// x−, x+, y−, y+, z−, z+).
    Outlet(u8),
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

/// The face rules of one lattice, their links and the state they keep between steps.
#[derive(Clone)]
pub(super) struct Boundary<const Q: usize> {
    /// The rule of each face: x−, x+, y−, y+, z−, z+.
    pub(super) faces: [Face; 6],
    /// Per edge class and direction `i`: where the population entering along `i` comes
    /// from ([`Link`]), the face rules resolved once instead of at every cell.
    pub(super) links: Vec<[Link; Q]>,
    /// The inlet's inflow velocity, cells/step, per cell of the x− face (index `y + ny z`).
    inflow: Vec<[f32; 3]>,
    /// The outlets' record: the velocity each cell next to an outlet face had after its
    /// last collision ([`OutletSlots`]).
    outlet_u: Vec<[f32; 3]>,
    /// Where each cell's entry of `outlet_u` is.
    slots: OutletSlots,
}

/// Where the cells next to outlet faces keep their last velocity in [`Boundary::outlet_u`]:
/// each outlet face's cells in a block, numbered across the face.
#[derive(Clone, Copy)]
struct OutletSlots {
    /// First entry of each face's block; `usize::MAX` for a face that is not an outlet.
    base: [usize; 6],
    /// Cells along x, y, z.
    n: [usize; 3],
}

impl OutletSlots {
    /// The blocks of the outlet faces among `faces` on a box of `n` cells, and how many
    /// entries they hold.
    fn new(faces: &[Face; 6], n: [usize; 3]) -> (Self, usize) {
        let (mut base, mut entries) = ([usize::MAX; 6], 0);
        for (face, b) in base.iter_mut().enumerate() {
            if faces[face] == Face::Outlet {
                let a = face / 2;
                *b = entries;
                entries += n[(a + 1) % 3] * n[(a + 2) % 3];
            }
        }
        (OutletSlots { base, n }, entries)
    }

    /// The entry of fluid cell `p` (padded coordinates), if it lies next to an outlet face:
    /// the first such face's, so that a cell on an edge of two outlet faces keeps one
    /// velocity, which both faces' links read.
    #[inline(always)]
    fn of(&self, p: [usize; 3]) -> Option<usize> {
        for face in 0..6 {
            let a = face / 2;
            let layer = if face % 2 == 0 { 1 } else { self.n[a] };
            if self.base[face] != usize::MAX && p[a] == layer {
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                return Some(self.base[face] + (p[b] - 1) + self.n[b] * (p[c] - 1));
            }
        }
        None
    }
}

impl<const Q: usize> Boundary<Q> {
    /// The rules of `faces` on a box of `n` cells, with the inlet's `inflow` and every
    /// record at velocity `u0`; the links follow from the box's offsets ([`LatticeOf::new`]).
    pub(super) fn new(faces: [Face; 6], n: [usize; 3], inflow: &[[f32; 3]], u0: [f32; 3]) -> Self {
        let (slots, entries) = OutletSlots::new(&faces, n);
        Boundary {
            faces,
            links: Vec::new(),
            inflow: inflow.to_vec(),
            outlet_u: vec![u0; entries],
            slots,
        }
    }

    /// Whether the faces of axis `a` wrap around.
    #[inline]
    pub(super) fn periodic(&self, a: usize) -> bool {
        self.faces[2 * a] == Face::Periodic
    }

    /// Bytes held by the rules' state.
    pub(super) fn bytes(&self) -> usize {
        (self.outlet_u.capacity() + self.inflow.capacity()) * 12
    }

    /// What a step's threads record through ([`FaceWrites`]): valid while this boundary
    /// lives, and taken from `&mut self` so that nothing else holds a reference to the
    /// records when the step starts.
    pub(super) fn writes(&mut self) -> FaceWrites {
        FaceWrites {
            outlet_u: Shared(self.outlet_u.as_mut_ptr()),
            slots: self.slots,
        }
    }
}

/// What the face rules record of a cell after its collision, written from the threads of
/// one step: each cell writes only its own entries.
#[derive(Clone, Copy)]
pub(super) struct FaceWrites {
    /// [`Boundary::outlet_u`].
    outlet_u: Shared<[f32; 3]>,
    /// Where each cell's entry is.
    slots: OutletSlots,
}

impl FaceWrites {
    /// Records fluid cell `p` (padded coordinates) after its collision, at velocity `u`.
    ///
    /// # Safety
    /// The [`Boundary`] these writes come from is alive and not otherwise written; `p` is a
    /// cell of its box; and no other thread records `p` during the call.
    #[inline(always)]
    pub(super) unsafe fn after_collision(self, p: [usize; 3], u: [f32; 3]) {
        if let Some(entry) = self.slots.of(p) {
            // SAFETY: `p` lies next to an outlet face, so its entry is inside `outlet_u`,
            // and only this cell reads or writes it.
            unsafe { *self.outlet_u.0.add(entry) = u };
        }
    }
}

impl<const Q: usize, V: VelocitySet<Q>> LatticeOf<Q, V> {
    /// The links of edge class `class` (every direction inside for a class no cell has).
    pub(super) fn links_of(&self, class: usize) -> [Link; Q] {
        let s = V::stencil();
        let offsets = &self.class_offsets[class];
        let mut links = [Link::Inside; Q];
        for i in 1..Q {
            // The source p − c_i is the neighbour along opp(i).
            let out = offsets[s.opp[i]].1;
            if out == 0 {
                continue;
            }
            let (mut rule, mut slip) = (None::<(Face, usize)>, 0usize);
            for a in 0..3 {
                if out & (1 << a) == 0 {
                    continue;
                }
                // Out below the first layer when c_i points up, above the last otherwise.
                let index = 2 * a + usize::from(s.c[i][a] < 0);
                let face = self.boundary.faces[index];
                if face == Face::Slip {
                    slip |= 1 << a;
                }
                if rule.is_none_or(|(r, _)| face.precedence() >= r.precedence()) {
                    rule = Some((face, index));
                }
            }
            let (rule, index) = rule.expect("the direction leaves the box");
            links[i] = match rule {
                Face::Wall(u) => Link::Wall(moving_wall(s, i, u)),
                Face::Inlet => Link::Inlet,
                Face::Outlet => Link::Outlet(index as u8),
                Face::Slip => Link::Mirror(self.mirror_of(class, i, slip)),
                Face::Periodic => unreachable!("periodic axes wrap"),
            };
        }
        links
    }

    /// The reflection that brings direction `i` into the cells of edge class `class` off
    /// the slip faces of the axes in mask `slip` ([`Mirror`]).
    fn mirror_of(&self, class: usize, i: usize, slip: usize) -> Mirror {
        let s = V::stencil();
        let p = self.class_cell(class).expect("a class with cells");
        // The direction sent along: `c_i` mirrored in the slip faces' normals.
        let mut sent = s.c[i];
        // Along the reflected axes the population returns to the layer it left from.
        let mut along = s.c[i];
        for a in 0..3 {
            if slip & (1 << a) != 0 {
                sent[a] = -sent[a];
                along[a] = 0;
            }
        }
        let k = (0..Q)
            .find(|&k| s.c[k] == sent)
            .expect("stencil is symmetric");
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

    /// The populations entering fluid cell `p` (padded index `n`) next to a face or with a
    /// neighbour across a periodic face, on a step of parity `ODD`: one statement per
    /// direction, so that with the direction and the parity constants the stencil's entries
    /// fold into the code and only the link's rule and the neighbour's flag are left to
    /// branch on.
    ///
    /// # Safety
    /// As [`LatticeOf::gather`].
    #[inline(always)]
    pub(super) unsafe fn gather_at_faces<const ODD: bool>(
        &self,
        f: *const f32,
        p: [usize; 3],
        n: usize,
        tally: &mut StepTally,
    ) -> [f32; Q] {
        let s = V::stencil();
        let class = self.edge_class(p);
        let (offsets, links) = (&self.class_offsets[class], &self.boundary.links[class]);
        let face_cell = (p[1] - 1) + self.n[1] * (p[2] - 1);
        // Once per cell, not per outlet link: every link of the cell reads the same entry.
        let outlet_entry = self.boundary.slots.of(p);
        let mut fin = [0.0f32; Q];
        let mut solid = 0u32;
        let before = tally.force[0];
        // SAFETY: the rest population's slot of `p`, inside the box.
        fin[0] = unsafe { self.load(f, n) };
        each_direction!(Q, I => {
            let back = s.opp[I];
            fin[I] = match links[I] {
                Link::Inside => {
                    // The source p − c_i is the neighbour along opp(i).
                    let si = (n as isize + offsets[back].0) as usize;
                    if self.flag[si] == FLUID {
                        let slot = if ODD { back * self.cells + si } else { I * self.cells + n };
                        // SAFETY: the slot the source left pointing at `p` (odd) or `p`'s own
                        // (even); the source is inside the box.
                        unsafe { self.load(f, slot) }
                    } else {
                        // Half-way bounce-back on a solid cell.
                        // SAFETY: the caller's contract.
                        let v = unsafe { self.sent::<ODD>(f, n, offsets, back) };
                        tally.bounce(s, back, v);
                        solid |= 1 << I;
                        v
                    }
                }
                // SAFETY: the caller's contract.
                Link::Wall(push) => unsafe { self.sent::<ODD>(f, n, offsets, back) + push },
                Link::Inlet => {
                    // Velocity bounce-back: a wall moving at the inflow velocity, which
                    // pushes the inflow's mass and momentum in.
                    let u = self.boundary.inflow[face_cell];
                    // SAFETY: the caller's contract.
                    let sent = unsafe { self.sent::<ODD>(f, n, offsets, back) };
                    sent + moving_wall(s, I, u)
                }
                Link::Outlet(face) => {
                    // Equilibrium at density 1 with the cell's own last velocity
                    // (zero-gradient velocity, fixed pressure). Anti-bounce-back was tried
                    // and is unstable at the low viscosities of the tunnel. No backflow
                    // against the stream: a wake vortex that reaches the outlet would
                    // otherwise pull air in through it and the run diverges. Air may enter
                    // across an open side or top (the wake draws it in), but with the free
                    // stream's velocity along the face: zero-gradient there too diverged at
                    // the car's real Reynolds number.
                    let entry = outlet_entry.expect("an outlet link's cell has an entry");
                    // Read through the pointer, not a reference to the whole vector: during a
                    // step other threads write the other cells' entries.
                    // SAFETY: `entry` is inside `outlet_u` (`OutletSlots::of`), and only
                    // `p`'s own collision writes it.
                    let mut u = unsafe { *self.boundary.outlet_u.as_ptr().add(entry) };
                    u[0] = u[0].max(0.0);
                    let a = usize::from(face / 2);
                    if a > 0 {
                        let far = self.boundary.inflow[face_cell];
                        let inward = if face % 2 == 1 { u[a] < 0.0 } else { u[a] > 0.0 };
                        if inward {
                            for (b, v) in u.iter_mut().enumerate() {
                                if b != a {
                                    *v = far[b];
                                }
                            }
                        }
                        // The air crosses an open face slowly (the car's displacement and
                        // its wake's entrainment, a few per cent of the stream); bounding
                        // that keeps an eddy leaving through it from feeding on itself.
                        let bound = OPEN_FACE_CROSSING * far[0].abs();
                        u[a] = u[a].clamp(-bound, bound);
                    }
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
                        // Not a link to the wall function: the solid lies off the face,
                        // not at p − c_i, so c_i gives no wall normal.
                        let v = unsafe { self.sent::<ODD>(f, n, offsets, back) };
                        tally.bounce(s, back, v);
                        v
                    }
                }
            };
        });
        self.slip_at_walls(&mut fin, solid, tally);
        tally.book(self.wall_kind[n], before);
        fin
    }
}

/// Largest speed across an open face (an outlet along the stream), as a fraction of the
/// stream's.
const OPEN_FACE_CROSSING: f32 = 0.5;

/// What a wall moving at `u` adds to the population it bounces back into direction `i`:
/// `6 w_i c_i·u`.
#[inline(always)]
fn moving_wall<const Q: usize>(s: &Stencil<Q>, i: usize, u: [f32; 3]) -> f32 {
    6.0 * s.w[i] * dot(s.c[i], u)
}

/// The equilibrium population along `i` at density 1 and velocity `u`.
#[inline(always)]
fn equilibrium_one<const Q: usize>(s: &Stencil<Q>, i: usize, u: [f32; 3]) -> f32 {
    let cu = 3.0 * dot(s.c[i], u);
    let usq = 1.5 * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    s.w[i] * (1.0 + cu + 0.5 * cu * cu - usq)
}
