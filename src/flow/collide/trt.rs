//! Two-relaxation-time (TRT) BGK collision, `aero validate --collision trt`.
//!
//! Why it is kept: it costs about what single-relaxation BGK costs, but the antisymmetric
//! rate is a free parameter. With the "magic" product Λ = (τ⁺ − ½)(τ⁻ − ½) = 3/16 the
//! half-way bounce-back wall sits exactly half a cell from the last fluid node for plane
//! Poiseuille flow, whatever the viscosity, which makes it the reference for the validation
//! cases at moderate viscosity. As ν → 0 at lattice speed 0.1 it is linearly unstable (see
//! [`super::regularised`]).

use super::super::stencil::VelocitySet;
use super::{
    c_dot, dot_const, lanes, one_minus_kinetic, Moments, Operator, Relaxation, Slots, State,
};

/// Smallest antisymmetric relaxation rate. With Λ fixed, ω⁻ → 0 as the viscosity → 0, and
/// the odd non-equilibrium modes that inlets and walls excite then never decay; they pile up
/// at the boundaries and destabilise low-viscosity runs. Below this floor Λ is given up.
const OMEGA_MINUS_FLOOR: f32 = 0.5;

/// The TRT collision.
pub(super) struct Trt;

/// Half the two TRT rates, `(ω⁺/2, ω⁻/2)`, from `a = 2τ`, with one division:
/// ω⁺/2 = 1/a and ω⁻/2 = (τ − ½)/(τ − ½ + 2Λ) = (a − 1)/d with d = a − 1 + 4Λ, so both
/// are quotients by `a·d`. ω⁻ is floored at [`OMEGA_MINUS_FLOOR`] as compare-and-select,
/// which vectorises; NaN gives the floor, as `f32::max` would.
#[inline(always)]
fn half_rates<const L: usize, const FMA: bool>(a: [f32; L], magic: f32) -> ([f32; L], [f32; L]) {
    let am1 = lanes::sub::<L, FMA>(a, lanes::splat(1.0));
    let d = lanes::add::<L, FMA>(am1, lanes::splat(4.0 * magic));
    let r = lanes::div::<L, FMA>(lanes::splat(1.0), lanes::mul::<L, FMA>(a, d));
    let hm = lanes::mul::<L, FMA>(lanes::mul::<L, FMA>(am1, a), r);
    (
        lanes::mul::<L, FMA>(d, r),
        lanes::max_or::<L, FMA>(hm, 0.5 * OMEGA_MINUS_FLOOR),
    )
}

impl Operator for Trt {
    /// The TRT update of a pair, with `h± = ω±/2`, is
    ///
    /// `f_a' = k₁ f_a − k₂ f_b + E + O`,  `f_b' = k₁ f_b − k₂ f_a + E − O`,
    ///
    /// `k₁ = 1 − h⁺ − h⁻`, `k₂ = h⁺ − h⁻`, where `E = ω⁺ f⁺ᵉᑫ` plus the even force term and
    /// `O = ω⁻ f⁻ᵉᑫ` plus the odd one (Guo et al. 2002, each part weighted by its own rate):
    /// `E = w (2h⁺ρ(1 − 3/2 u²) − 3 (1 − h⁺) u·g + 9 h⁺ ρ (c·u)² + 9 (1 − h⁺)(c·g)(c·u))`
    /// and `O = w (6 h⁻ ρ c·u + 3 (1 − h⁻) c·g)`. The per-cell factors of `E` and `O` are
    /// formed once per weight, so a pair costs a few multiply-adds. Every branch depends on
    /// the stencil or the settings (constants for all cells), none on the data.
    #[inline(always)]
    fn collide<const Q: usize, V: VelocitySet<Q>, const L: usize, const FMA: bool>(
        f: &mut impl Slots<L>,
        r: &Relaxation,
        force: Option<[f32; 3]>,
    ) -> State<L> {
        // The stencil of a type, not an argument: its velocities and weights are then
        // constants, which the pair loop's branches need to fold away.
        let s = V::stencil();
        let Moments {
            rho, u, two_tau, ..
        } = Moments::of::<Q, FMA>(s, f, r, force, false);
        let g = force.unwrap_or([0.0; 3]);
        let (hp, hm) = half_rates::<L, FMA>(two_tau, r.magic);

        // Per-cell factors of E and O (see above), before the weight.
        let k1 = lanes::sub::<L, FMA>(lanes::sub::<L, FMA>(lanes::splat(1.0), hp), hm);
        let k2 = lanes::sub::<L, FMA>(hp, hm);
        // 1 − 3/2 u², the velocity-independent part of every symmetric equilibrium.
        let base = one_minus_kinetic::<L, FMA>(u);
        let hr = lanes::mul::<L, FMA>(hp, rho);
        let mut e0 = lanes::mul::<L, FMA>(lanes::add::<L, FMA>(hr, hr), base);
        let e2 = lanes::mul::<L, FMA>(lanes::splat(9.0), hr);
        let o1 = lanes::mul::<L, FMA>(lanes::splat(6.0), lanes::mul::<L, FMA>(hm, rho));
        let (mut ecg, mut ocg, mut src0) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
        if force.is_some() {
            let ke = lanes::sub::<L, FMA>(lanes::splat(1.0), hp);
            let ug = dot_const::<L, FMA>(u, g);
            src0 = lanes::mul::<L, FMA>(lanes::splat(-3.0), lanes::mul::<L, FMA>(ke, ug));
            e0 = lanes::add::<L, FMA>(e0, src0);
            ecg = lanes::mul::<L, FMA>(lanes::splat(9.0), ke);
            ocg = lanes::mul::<L, FMA>(
                lanes::splat(3.0),
                lanes::sub::<L, FMA>(lanes::splat(1.0), hm),
            );
        }
        // c₀ = 0: f₀' = f₀ − ω⁺ (f₀ − w₀ ρ (1 − 3/2 u²)) + w₀ (the even force term). The
        // rest weight is large, so this direction relaxes its non-equilibrium part: the pair
        // form's sum of large terms would cost it several roundings of 2 w₀.
        let w0 = s.w[0];
        let f0 = f.load(0);
        let neq0 = lanes::madd::<L, FMA>(lanes::mul::<L, FMA>(lanes::splat(-w0), rho), base, f0);
        let mut out0 =
            lanes::madd::<L, FMA>(lanes::neg::<L, FMA>(lanes::add::<L, FMA>(hp, hp)), neq0, f0);
        if force.is_some() {
            out0 = lanes::madd::<L, FMA>(lanes::splat(w0), src0, out0);
        }
        f.store(0, out0);
        each_pair!(Q, K => {
            let c = s.c[K];
            let w = lanes::splat(s.w[K]);
            let cu = lanes::c_dot::<L, FMA>(c, u);
            let (e, o);
            // The force branch outside the lane loops: one inside keeps them scalar.
            if force.is_some() {
                let wcg = lanes::splat(s.w[K] * c_dot(c, g));
                let inner = lanes::madd::<L, FMA>(lanes::mul::<L, FMA>(w, e2), cu, lanes::mul::<L, FMA>(wcg, ecg));
                e = lanes::madd::<L, FMA>(inner, cu, lanes::mul::<L, FMA>(w, e0));
                o = lanes::madd::<L, FMA>(lanes::mul::<L, FMA>(w, o1), cu, lanes::mul::<L, FMA>(wcg, ocg));
            } else {
                e = lanes::madd::<L, FMA>(
                    lanes::mul::<L, FMA>(lanes::mul::<L, FMA>(w, e2), cu),
                    cu,
                    lanes::mul::<L, FMA>(w, e0),
                );
                o = lanes::mul::<L, FMA>(lanes::mul::<L, FMA>(w, o1), cu);
            }
            let (ep, em) = (lanes::add::<L, FMA>(e, o), lanes::sub::<L, FMA>(e, o));
            let (fa, fb) = (f.load(K), f.load(K + 1));
            let nk2 = lanes::neg::<L, FMA>(k2);
            f.store(K, lanes::madd::<L, FMA>(k1, fa, lanes::madd::<L, FMA>(nk2, fb, ep)));
            f.store(K + 1, lanes::madd::<L, FMA>(k1, fb, lanes::madd::<L, FMA>(nk2, fa, em)));
        });
        (rho, u)
    }
}

#[cfg(test)]
mod tests {
    use super::super::super::stencil::{SetQ19, SetQ27, Stencil};
    use super::super::tests::perturbed;
    use super::super::{collide, dot, equilibrium, moments, Collision};
    use super::*;

    /// The collision written direction by direction, with the equilibrium stored: the
    /// textbook form the pair kernel must reproduce.
    fn reference<const Q: usize>(
        s: &Stencil<Q>,
        f: &mut [f32; Q],
        r: &Relaxation,
        force: Option<[f32; 3]>,
    ) {
        let (rho, j) = moments(s, f);
        let g = force.unwrap_or([0.0; 3]);
        let u = [
            (j[0] + 0.5 * g[0]) / rho,
            (j[1] + 0.5 * g[1]) / rho,
            (j[2] + 0.5 * g[2]) / rho,
        ];
        let feq = equilibrium(s, rho, u);
        let mut p = [[0.0f32; 3]; 3];
        for i in 0..Q {
            for a in 0..3 {
                for b in 0..3 {
                    p[a][b] += (f[i] - feq[i]) * (s.c[i][a] * s.c[i][b]) as f32;
                }
            }
        }
        let q: f32 = p.iter().flatten().map(|v| v * v).sum();
        let c2 = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        let tau = 0.5 * (r.tau + (r.tau * r.tau + c2 * q.sqrt() / rho).sqrt());
        let wp = 1.0 / tau;
        let wm = (1.0 / (0.5 + r.magic / (tau - 0.5))).max(OMEGA_MINUS_FLOOR);
        let post: Vec<f32> = (0..Q)
            .map(|i| {
                let o = s.opp[i];
                let plus = 0.5 * (f[i] - feq[i] + f[o] - feq[o]);
                let minus = 0.5 * (f[i] - feq[i] - (f[o] - feq[o]));
                let cu = dot(s.c[i], u);
                let cg = dot(s.c[i], g);
                let ug = u[0] * g[0] + u[1] * g[1] + u[2] * g[2];
                let even = s.w[i] * (9.0 * cu * cg - 3.0 * ug);
                let odd = s.w[i] * 3.0 * cg;
                f[i] - wp * plus - wm * minus + (1.0 - 0.5 * wp) * even + (1.0 - 0.5 * wm) * odd
            })
            .collect();
        f.copy_from_slice(&post);
    }

    fn check_against_reference<const Q: usize, V: VelocitySet<Q>>() {
        let s = V::stencil();
        for (smagorinsky, force) in [
            (0.0, None),
            (0.16, None),
            (0.0, Some([1e-4, -2e-5, 3e-5])),
            (0.16, Some([1e-4, -2e-5, 3e-5])),
        ] {
            let r = Relaxation {
                tau: 0.503,
                smagorinsky,
                magic: 3.0 / 16.0,
                collision: Collision::Trt,
            };
            for seed in 0..16 {
                let mut want = perturbed(s, seed);
                let mut got = want;
                reference(s, &mut want, &r, force);
                collide::<Q, V, false>(&mut got, &r, force);
                for i in 0..Q {
                    assert!(
                        (got[i] - want[i]).abs() < 2e-7,
                        "{} C = {smagorinsky} force {force:?} cell {seed} direction {i}: {} vs {}",
                        s.name,
                        got[i],
                        want[i]
                    );
                }
            }
        }
    }

    #[test]
    fn pair_kernel_matches_the_direction_by_direction_collision() {
        check_against_reference::<19, SetQ19>();
        check_against_reference::<27, SetQ27>();
    }
}
