//! `StepTally`: what the solid cells of a lattice received during one step.

use super::stencil::Stencil;
use super::wall_kind::WallKind;

/// What the solid cells received during one step, lattice units.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTally {
    /// Momentum given to the solid cells, `Σ 2 f c` over solid links (plus what a wall
    /// function's slip adds).
    pub force: [f64; 3],
    /// Population mass bounced back by solid cells.
    pub bounced: f64,
    /// `force[0]` (along the stream) by the kind of fluid cell whose links gave it, indexed
    /// by `WallKind as usize`; the kinds sum to `force[0]`.
    pub drag_by_kind: [f64; WallKind::COUNT],
}

impl StepTally {
    pub(super) fn add(&mut self, o: &StepTally) {
        for a in 0..3 {
            self.force[a] += o.force[a];
        }
        self.bounced += o.bounced;
        for (mine, theirs) in self.drag_by_kind.iter_mut().zip(&o.drag_by_kind) {
            *mine += theirs;
        }
    }

    /// Books what `force[0]` gained since it was `before` (one cell's links) to `kind`.
    #[inline(always)]
    pub(super) fn book(&mut self, kind: WallKind, before: f64) {
        self.drag_by_kind[kind as usize] += self.force[0] - before;
    }

    /// Counts population `v` that a solid cell bounced back along direction `k` (the
    /// direction it had been sent along): momentum `2 (v − w_k) c_k` goes to the solid. The
    /// rest state's share `2 w_k c_k` is left out: it sums to zero over a closed body but
    /// not over one standing on the floor, where it would add the reference pressure times
    /// the top area to the lift.
    #[inline(always)]
    pub(super) fn bounce<const Q: usize>(&mut self, s: &Stencil<Q>, k: usize, v: f32) {
        let m = 2.0 * (v as f64 - s.w[k] as f64);
        for a in 0..3 {
            self.force[a] += m * s.c[k][a] as f64;
        }
        self.bounced += v as f64;
    }
}
