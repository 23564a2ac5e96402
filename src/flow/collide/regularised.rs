//! Recursive regularised collision (Malaspinas 2015; Coreixas et al. 2017), the default.
//!
//! Why: the tunnel runs at a car's Reynolds number, so its molecular viscosity is nearly
//! zero (τ → ½) while the stream moves at Mach 0.17. There TRT and BGK are linearly
//! unstable: their non-hydrodynamic (ghost) modes and the bulk part of the momentum flux
//! relax at a rate near 2, so they flip sign every step without decaying, and a uniform
//! stream fills with velocity noise of about 30 % of its speed (BENCHMARKS.md, "Freestream
//! noise"). This collision rebuilds each cell from its hydrodynamic moments only (density,
//! momentum, the deviatoric momentum flux and the third-order moments tied to them), so
//! those modes are reset every step and the stream stays quiet to 3e-4 of its speed at the
//! same settings. Its price: the odd moments relax at rate 1, so a bounce-back wall sits
//! half-way only to first order in τ − ½ (Poiseuille is 0.1 % off at 16 cells, a radius-4
//! sphere's drag 5-8 points further from Schiller–Naumann than TRT's).

use super::super::stencil::VelocitySet;
use super::{
    c_dot, dot_const, lanes, one_minus_kinetic, Moments, Operator, Relaxation, Slots, State,
};

/// The recursive regularised collision.
pub(super) struct Regularised;

impl Operator for Regularised {
    /// Rebuilds each cell from its moments: the equilibrium up to the third Hermite order
    /// the velocity set carries, the relaxed deviatoric non-equilibrium momentum flux
    /// `P = (1 − ω) dev Π⁽ⁿᵉᑫ⁾`, and the third-order non-equilibrium that the
    /// Chapman–Enskog expansion ties to it, `a_αβγ = u_α P_βγ + u_β P_αγ + u_γ P_αβ` (the
    /// recursion). Every other non-equilibrium part is dropped each step: the ghost modes
    /// that TRT and BGK leave undamped as ν → 0, and the bulk part (the trace of Π⁽ⁿᵉᑫ⁾),
    /// whose undamped sound waves feed the instability of a fast stream at low viscosity.
    /// Dropping the bulk part is relaxing it at rate 1, a bulk viscosity of
    /// 2/3 c_s² (1/ω_b − ½) = 1/9 cell²/step by the usual formula (not measured here).
    ///
    /// A pair is `f_a' = E + O`, `f_b' = E − O`, with
    /// `E = w (ρ (1 − 3/2 u²) + 9/2 ρ (c·u)² + 9/2 cc:P + (1 − h)(9 (c·u)(c·g) − 3 u·g))` and
    /// `O = w (3 ρ c·u + Σ b_k H_k(c) + 3/2 c·g)`, where `h = ω/2`, `H_ααβ = c_α² c_β − c_β/3`
    /// and the odd force term has rate 1, which conserves momentum. `b_k` holds the
    /// third-order moments `A_ααβ = ρ u_α² u_β + a_ααβ`: on D3Q27 `b = 27/2 A` (and
    /// `27 A_xyz` for `H_xyz`); on D3Q19 the polynomials alias in pairs (`H_xxy` with
    /// `H_yzz`, ⟨H_xxy H_yzz⟩ = −1/27), so `b₁ = 18 A₁ + 9 A₂`, `b₂ = 9 A₁ + 18 A₂`, which
    /// gives each of the pair its own moment exactly.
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
            rho,
            u,
            neq,
            two_tau,
            ..
        } = Moments::of::<Q, FMA>(s, f, r, force, true);
        let hp = lanes::div(lanes::splat(1.0), two_tau);
        // Index of P_αβ in `p`, and the mixed moments (α, β) of A_ααβ in an order that puts the
        // pairs D3Q19 aliases side by side: (xxy, yzz), (xzz, xyy), (yyz, xxz).
        const P: [[usize; 3]; 3] = [[0, 3, 4], [3, 1, 5], [4, 5, 2]];
        const MIXED: [[usize; 2]; 6] = [[0, 1], [2, 1], [2, 0], [1, 0], [1, 2], [0, 2]];
        let keep = lanes::sub(lanes::splat(1.0), lanes::add(hp, hp));
        let trace = lanes::add(lanes::add(neq[0], neq[1]), neq[2]);
        let third = lanes::mul(trace, lanes::splat(1.0 / 3.0));
        let mut p = neq;
        for a in 0..3 {
            p[a] = lanes::sub(neq[a], third);
        }
        for v in p.iter_mut() {
            *v = lanes::mul(keep, *v);
        }
        let mut big_a = [[0.0f32; L]; 6];
        for (k, [a, b]) in MIXED.into_iter().enumerate() {
            let eq = lanes::mul(lanes::mul(rho, u[a]), lanes::mul(u[a], u[b]));
            let two_ua = lanes::add(u[a], u[a]);
            let rec = lanes::madd::<L, FMA>(two_ua, p[P[a][b]], lanes::mul(u[b], p[P[a][a]]));
            big_a[k] = lanes::add(eq, rec);
        }
        let mut b3 = [[0.0f32; L]; 6];
        let mut b_xyz = [0.0f32; L];
        if Q == 27 {
            for k in 0..6 {
                b3[k] = lanes::mul(lanes::splat(13.5), big_a[k]);
            }
            let eq = lanes::mul(lanes::mul(rho, u[0]), lanes::mul(u[1], u[2]));
            let rec = lanes::madd::<L, FMA>(
                u[0],
                p[5],
                lanes::madd::<L, FMA>(u[1], p[4], lanes::mul(u[2], p[3])),
            );
            b_xyz = lanes::mul(lanes::splat(27.0), lanes::add(eq, rec));
        } else {
            for k in (0..6).step_by(2) {
                let (a1, a2) = (big_a[k], big_a[k + 1]);
                b3[k] = lanes::madd::<L, FMA>(
                    lanes::splat(18.0),
                    a1,
                    lanes::mul(lanes::splat(9.0), a2),
                );
                b3[k + 1] = lanes::madd::<L, FMA>(
                    lanes::splat(9.0),
                    a1,
                    lanes::mul(lanes::splat(18.0), a2),
                );
            }
        }

        let g = force.unwrap_or([0.0; 3]);
        let base = lanes::mul(rho, one_minus_kinetic::<L, FMA>(u));
        let rho3 = lanes::mul(lanes::splat(3.0), rho);
        let rho45 = lanes::mul(lanes::splat(4.5), rho);
        // The even force factor (1 − h) and its velocity-only part −3 (1 − h) u·g.
        let (mut ke9, mut src0) = ([0.0f32; L], [0.0f32; L]);
        if force.is_some() {
            let ke = lanes::sub(lanes::splat(1.0), hp);
            let ug = dot_const::<L, FMA>(u, g);
            ke9 = lanes::mul(lanes::splat(9.0), ke);
            src0 = lanes::mul(lanes::splat(-3.0), lanes::mul(ke, ug));
        }
        let base = if force.is_some() {
            lanes::add(base, src0)
        } else {
            base
        };
        // c = 0: cc:P = 0 and the third-order polynomials vanish.
        f.store(0, lanes::mul(lanes::splat(s.w[0]), base));
        each_pair!(Q, K => {
            let c = s.c[K];
            let w = lanes::splat(s.w[K]);
            let cu = lanes::c_dot(c, u);
            // cc:P with the lattice velocity's constant products.
            let mut ccp = [0.0f32; L];
            for a in 0..3 {
                ccp = lanes::add_const_scaled(ccp, (c[a] * c[a]) as f32, p[a]);
            }
            ccp = lanes::add_const_scaled(ccp, (2 * c[0] * c[1]) as f32, p[3]);
            ccp = lanes::add_const_scaled(ccp, (2 * c[0] * c[2]) as f32, p[4]);
            ccp = lanes::add_const_scaled(ccp, (2 * c[1] * c[2]) as f32, p[5]);
            let mut odd3 = [0.0f32; L];
            for (k, [a, b]) in MIXED.into_iter().enumerate() {
                let h = (c[a] * c[a] * c[b]) as f32 - c[b] as f32 / 3.0;
                odd3 = lanes::add_const_scaled(odd3, h, b3[k]);
            }
            if Q == 27 {
                odd3 = lanes::add_const_scaled(odd3, (c[0] * c[1] * c[2]) as f32, b_xyz);
            }
            let mut even = lanes::madd::<L, FMA>(lanes::mul(rho45, cu), cu, base);
            even = lanes::madd::<L, FMA>(lanes::splat(4.5), ccp, even);
            let mut odd = lanes::madd::<L, FMA>(rho3, cu, odd3);
            if force.is_some() {
                let cg = c_dot(c, g);
                even = lanes::madd::<L, FMA>(lanes::mul(ke9, cu), lanes::splat(cg), even);
                odd = lanes::add(odd, lanes::splat(1.5 * cg));
            }
            let (e, o) = (lanes::mul(w, even), lanes::mul(w, odd));
            f.store(K, lanes::add(e, o));
            f.store(K + 1, lanes::sub(e, o));
        });
        (rho, u)
    }
}

#[cfg(test)]
mod tests {
    use super::super::super::stencil::{SetQ19, SetQ27, Stencil, D3Q19};
    use super::super::tests::perturbed;
    use super::super::{collide, equilibrium, moments, Collision};
    use super::*;

    /// Third-order Hermite moment ⟨f H_ααβ⟩ of populations `f` (α ≠ β).
    fn hermite3<const Q: usize>(s: &Stencil<Q>, f: &[f32; Q], a: usize, b: usize) -> f64 {
        (0..Q)
            .map(|i| {
                let c = s.c[i].map(|v| v as f64);
                f[i] as f64 * (c[a] * c[a] * c[b] - c[b] / 3.0)
            })
            .sum()
    }

    /// The regularised collision keeps mass, adds the force's momentum, relaxes the
    /// deviatoric momentum flux at its rate, drops the bulk part, and carries the third-order
    /// moments of the recursion: each checked on the output's own moments, computed
    /// direction by direction in f64.
    fn check_regularised<const Q: usize, V: VelocitySet<Q>>() {
        let s = V::stencil();
        for force in [None, Some([1e-4, -2e-5, 3e-5])] {
            let r = Relaxation::for_viscosity(1e-3, 0.0).with(Collision::Regularised);
            for seed in 0..8 {
                let f_in = perturbed(s, seed);
                let mut f = f_in;
                let (rho, u) = collide::<Q, V, false>(&mut f, &r, force);
                let g = force.unwrap_or([0.0; 3]);
                let (rho_in, j_in) = moments(s, &f_in);
                let (rho_out, j_out) = moments(s, &f);
                assert!(
                    (rho_in - rho_out).abs() < 1e-6,
                    "{} mass {rho_in} {rho_out}",
                    s.name
                );
                assert!((rho - rho_in).abs() < 1e-6);
                for a in 0..3 {
                    assert!(
                        (j_out[a] - (j_in[a] + g[a])).abs() < 1e-6,
                        "{} momentum",
                        s.name
                    );
                }
                // Π⁽ⁿᵉᑫ⁾ before and after, in f64.
                let neq = |f: &[f32; Q], a: usize, b: usize| -> f64 {
                    let pi: f64 = (0..Q)
                        .map(|i| f[i] as f64 * (s.c[i][a] * s.c[i][b]) as f64)
                        .sum();
                    let eq = rho as f64
                        * (u[a] as f64 * u[b] as f64 + if a == b { 1.0 / 3.0 } else { 0.0 });
                    pi - eq
                };
                let omega = 1.0 / r.tau as f64;
                let trace_in: f64 = (0..3).map(|a| neq(&f_in, a, a)).sum();
                for (a, b) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)] {
                    let dev = neq(&f_in, a, b) - if a == b { trace_in / 3.0 } else { 0.0 };
                    let source = (1.0 - omega / 2.0) * (u[a] * g[b] + u[b] * g[a]) as f64;
                    let want = (1.0 - omega) * dev + source;
                    let got = neq(&f, a, b);
                    assert!(
                        (got - want).abs() < 2e-6,
                        "{} Π_{a}{b}: {got} vs {want}",
                        s.name
                    );
                }
                // The recursion's third-order moments, each A_ααβ exactly.
                for (a, b) in [(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)] {
                    let p = |x: usize, y: usize| {
                        let d = neq(&f_in, x, y) - if x == y { trace_in / 3.0 } else { 0.0 };
                        (1.0 - omega) * d
                    };
                    let (ua, ub) = (u[a] as f64, u[b] as f64);
                    let want = rho as f64 * ua * ua * ub + 2.0 * ua * p(a, b) + ub * p(a, a);
                    let got = hermite3(s, &f, a, b);
                    assert!(
                        (got - want).abs() < 2e-6,
                        "{} A_{a}{a}{b}: {got} vs {want}",
                        s.name
                    );
                }
            }
        }
    }

    #[test]
    fn regularised_collision_keeps_its_moments() {
        check_regularised::<19, SetQ19>();
        check_regularised::<27, SetQ27>();
    }

    /// A uniform stream in the regularised collision's own equilibrium stays where it is.
    #[test]
    fn regularised_collision_leaves_its_equilibrium_alone() {
        let r = Relaxation::for_viscosity(1e-6, 0.16).with(Collision::Regularised);
        let mut f = equilibrium(&D3Q19, 1.0, [0.1, 0.02, -0.01]);
        collide::<19, SetQ19, false>(&mut f, &r, None);
        let once = f;
        collide::<19, SetQ19, false>(&mut f, &r, None);
        for i in 0..19 {
            assert!((f[i] - once[i]).abs() < 1e-7, "direction {i}");
        }
    }
}
