//! The collision: two-relaxation-time (TRT) BGK with a Smagorinsky subgrid model and Guo forcing.
//!
//! Why TRT: it costs about what single-relaxation BGK costs, but the antisymmetric rate is a
//! free parameter. With the "magic" product Λ = (τ⁺ − ½)(τ⁻ − ½) = 3/16 the half-way
//! bounce-back wall sits exactly half a cell from the last fluid node for plane Poiseuille
//! flow, whatever the viscosity, so wall positions and therefore forces do not drift with the
//! Reynolds number. Why Smagorinsky: a car at the tunnel's Reynolds number is far from
//! resolved on a voxel grid; the subgrid eddy viscosity ν_t = (C_s Δ)² |S| raises the local
//! relaxation time where the strain is large, which keeps the under-resolved shear layers
//! stable, and vanishes in smooth flow. |S| comes locally from the non-equilibrium momentum
//! flux Π⁽ⁿᵉᑫ⁾, so the model needs no finite differences (Hou et al. 1996).

// Kernels index several per-direction arrays with one direction index.
#![allow(clippy::needless_range_loop)]

use super::stencil::Stencil;

/// Smallest antisymmetric relaxation rate. With Λ fixed, ω⁻ → 0 as the viscosity → 0, and
/// the odd non-equilibrium modes that inlets and walls excite then never decay; they pile up
/// at the boundaries and destabilise low-viscosity runs. Below this floor Λ is given up.
const OMEGA_MINUS_FLOOR: f32 = 0.5;

/// Relaxation settings, lattice units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxation {
    /// Molecular relaxation time τ₀ = 3ν + ½ (> ½).
    pub tau: f32,
    /// Smagorinsky constant `C_s` (0 = no subgrid model; 0.1–0.2 is usual).
    pub smagorinsky: f32,
    /// TRT magic parameter Λ (3/16 places bounce-back walls exactly for Poiseuille flow).
    pub magic: f32,
}

impl Relaxation {
    /// Relaxation for kinematic viscosity `nu` (cells²/step) with the given subgrid constant
    /// and Λ = 3/16.
    pub fn for_viscosity(nu: f32, smagorinsky: f32) -> Self {
        Relaxation {
            tau: 3.0 * nu + 0.5,
            smagorinsky,
            magic: 3.0 / 16.0,
        }
    }
}

/// `w_i ρ (1 + 3 c·u + 9/2 (c·u)² − 3/2 u²)`, second-order equilibrium.
#[inline(always)]
pub fn equilibrium<const Q: usize>(s: &Stencil<Q>, rho: f32, u: [f32; 3]) -> [f32; Q] {
    let usq = 1.5 * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    let mut feq = [0.0; Q];
    for i in 0..Q {
        let cu = 3.0 * dot(s.c[i], u);
        feq[i] = s.w[i] * rho * (1.0 + cu + 0.5 * cu * cu - usq);
    }
    feq
}

#[inline(always)]
fn dot(c: [i32; 3], u: [f32; 3]) -> f32 {
    c[0] as f32 * u[0] + c[1] as f32 * u[1] + c[2] as f32 * u[2]
}

/// Density and momentum Σf, Σf c.
#[inline(always)]
pub fn moments<const Q: usize>(s: &Stencil<Q>, f: &[f32; Q]) -> (f32, [f32; 3]) {
    let mut rho = 0.0;
    let mut j = [0.0f32; 3];
    for i in 0..Q {
        rho += f[i];
        for a in 0..3 {
            j[a] += f[i] * s.c[i][a] as f32;
        }
    }
    (rho, j)
}

/// Cells collided side by side by the bulk path: each operation runs over `LANES`
/// neighbouring cells, one 256-bit register of `f32`, which the compiler turns into SIMD
/// instructions.
pub const LANES: usize = 8;

/// Runs `body` once per pair of opposite directions `(K, K + 1)`, `K = 1, 3, 5, …` below `Q`,
/// with `K` a constant: the pair's velocity and weight are then constants too, so every
/// branch on them folds away and the lane loops inside vectorise. (A runtime loop over the
/// pairs would leave the compiler a per-lane loop with the velocity in a register.)
macro_rules! each_pair {
    ($q:expr, $k:ident => $body:block) => {
        each_pair!(@ $q, $k, $body, 1 3 5 7 9 11 13 15 17 19 21 23 25)
    };
    (@ $q:expr, $k:ident, $body:block, $($n:literal)*) => {
        $({
            const $k: usize = $n;
            if $k < $q $body
        })*
    };
}

/// `a·b + c`, fused into one rounding when `FMA` (the AVX2 + FMA kernel), two otherwise.
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `acc + c·v` for a lattice velocity component `c` ∈ {−1, 0, 1}: no arithmetic at all for 0.
/// `c` is a constant once the kernel is unrolled, so the branch folds away.
#[inline(always)]
fn add_scaled(acc: f32, c: i32, v: f32) -> f32 {
    match c {
        0 => acc,
        1 => acc + v,
        -1 => acc - v,
        _ => acc + c as f32 * v,
    }
}

/// `c·u` for one lattice velocity, skipping the zero components.
#[inline(always)]
fn c_dot(c: [i32; 3], u: [f32; 3]) -> f32 {
    let mut s = 0.0;
    let mut first = true;
    for a in 0..3 {
        if c[a] != 0 {
            if first {
                s = if c[a] == 1 { u[a] } else { c[a] as f32 * u[a] };
                first = false;
            } else {
                s = add_scaled(s, c[a], u[a]);
            }
        }
    }
    s
}

/// Collides one cell's populations in place under body force `force` (per unit volume,
/// lattice units; `None` for none). Returns the density and the velocity
/// `u = (Σ f c + F/2) / ρ` of the cell before collision. [`collide_lanes`] with one lane;
/// the lattice always collides full batches, the tests check that a lane does not depend on
/// its neighbours.
#[cfg(test)]
pub fn collide<const Q: usize, const FMA: bool>(
    s: &Stencil<Q>,
    f: &mut [f32; Q],
    r: &Relaxation,
    force: Option<[f32; 3]>,
) -> (f32, [f32; 3]) {
    let mut lanes = [[0.0f32; 1]; Q];
    for i in 0..Q {
        lanes[i][0] = f[i];
    }
    let (rho, u) = collide_lanes::<Q, 1, FMA>(s, &mut lanes, r, force);
    for i in 0..Q {
        f[i] = lanes[i][0];
    }
    (rho[0], [u[0][0], u[1][0], u[2][0]])
}

/// [`collide`] for `L` cells at once; `f[i][l]` is population `i` of cell `l`. Returns
/// each cell's density and velocity before collision.
///
/// Directions `2k − 1` and `2k` are opposite, so the kernel works on the pair sums
/// `f⁺ = f_a + f_b` and differences `f⁻ = f_a − f_b`: the density and the momentum flux Π
/// need only the sums, the momentum only the differences, and the TRT collision relaxes
/// exactly these two parts. The equilibrium is never stored: its symmetric part is
/// `w ρ (1 + 9/2 (c·u)² − 3/2 u²)` and its antisymmetric part `3 w ρ c·u` per direction,
/// and its momentum flux is `ρ/3 δ + ρ u u` in closed form, so Π⁽ⁿᵉᑫ⁾ = Π − ρ/3 δ − ρ u u.
/// Every branch depends on the stencil (a constant), none on the data.
#[inline(always)]
pub fn collide_lanes<const Q: usize, const L: usize, const FMA: bool>(
    s: &Stencil<Q>,
    f: &mut [[f32; L]; Q],
    r: &Relaxation,
    force: Option<[f32; 3]>,
) -> ([f32; L], [[f32; L]; 3]) {
    // Moments from the pair sums and differences.
    let mut rho = f[0];
    let mut j = [[0.0f32; L]; 3];
    // Π in the order xx, yy, zz, xy, xz, yz.
    let mut pi = [[0.0f32; L]; 6];
    each_pair!(Q, K => {
        let c = s.c[K];
        for l in 0..L {
            let plus = f[K][l] + f[K + 1][l];
            let minus = f[K][l] - f[K + 1][l];
            rho[l] += plus;
            for a in 0..3 {
                j[a][l] = add_scaled(j[a][l], c[a], minus);
                // c_a² is 0 or 1.
                pi[a][l] = add_scaled(pi[a][l], c[a] * c[a], plus);
            }
            pi[3][l] = add_scaled(pi[3][l], c[0] * c[1], plus);
            pi[4][l] = add_scaled(pi[4][l], c[0] * c[2], plus);
            pi[5][l] = add_scaled(pi[5][l], c[1] * c[2], plus);
        }
    });
    // Each loop below runs over the lanes without a branch inside, so it vectorises; the
    // branches on the force and the subgrid model are the same for every cell.
    let g = force.unwrap_or([0.0; 3]);
    let mut inv = [0.0f32; L];
    for l in 0..L {
        inv[l] = 1.0 / rho[l];
    }
    // ρu = Σ f c + F/2.
    let mut jj = j;
    if force.is_some() {
        for a in 0..3 {
            for l in 0..L {
                jj[a][l] = madd::<FMA>(0.5, g[a], j[a][l]);
            }
        }
    }
    let mut u = [[0.0f32; L]; 3];
    for a in 0..3 {
        for l in 0..L {
            u[a][l] = jj[a][l] * inv[l];
        }
    }
    // 1 − 3/2 u², the velocity-independent part of every symmetric equilibrium.
    let mut base = [0.0f32; L];
    for l in 0..L {
        let usq = madd::<FMA>(u[1][l], u[1][l], u[0][l] * u[0][l]);
        let usq = madd::<FMA>(u[2][l], u[2][l], usq);
        base[l] = madd::<FMA>(-1.5, usq, 1.0);
    }
    let mut tau = [r.tau; L];
    if r.smagorinsky > 0.0 {
        let smag = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        for l in 0..L {
            // |Π⁽ⁿᵉᑫ⁾| from the six independent components of the symmetric tensor.
            let third = rho[l] * (1.0 / 3.0);
            let xx = pi[0][l] - madd::<FMA>(jj[0][l], u[0][l], third);
            let yy = pi[1][l] - madd::<FMA>(jj[1][l], u[1][l], third);
            let zz = pi[2][l] - madd::<FMA>(jj[2][l], u[2][l], third);
            let xy = madd::<FMA>(-jj[0][l], u[1][l], pi[3][l]);
            let xz = madd::<FMA>(-jj[0][l], u[2][l], pi[4][l]);
            let yz = madd::<FMA>(-jj[1][l], u[2][l], pi[5][l]);
            let off = madd::<FMA>(xy, xy, madd::<FMA>(xz, xz, yz * yz));
            let q = madd::<FMA>(xx, xx, madd::<FMA>(yy, yy, madd::<FMA>(zz, zz, 2.0 * off)));
            // τ = ½ (τ₀ + √(τ₀² + 18 √2 C² |Π| / ρ)), from ν₀ + (CΔ)²|S| = c_s²(τ − ½).
            tau[l] = 0.5 * (r.tau + madd::<FMA>(smag * q.sqrt(), inv[l], r.tau * r.tau).sqrt());
        }
    }
    let mut wp = [0.0f32; L];
    let mut wm = [0.0f32; L];
    for l in 0..L {
        wp[l] = 1.0 / tau[l];
        // ω⁻ = 1 / (½ + Λ/(τ − ½)) = (τ − ½) / (½ (τ − ½) + Λ), one division. The floor
        // as compare-and-select, which vectorises; NaN gives the floor, as `f32::max` would.
        let t = tau[l] - 0.5;
        let w = t / madd::<FMA>(0.5, t, r.magic);
        wm[l] = if w > OMEGA_MINUS_FLOOR {
            w
        } else {
            OMEGA_MINUS_FLOOR
        };
    }

    // Relaxation; Guo et al. (2002) forcing split into its even and odd parts so each part
    // is weighted by its own relaxation rate.
    let mut ke = [0.0f32; L];
    let mut ko = [0.0f32; L];
    let mut ug = [0.0f32; L];
    if force.is_some() {
        for l in 0..L {
            ke[l] = madd::<FMA>(-0.5, wp[l], 1.0);
            ko[l] = madd::<FMA>(-0.5, wm[l], 1.0);
            ug[l] = madd::<FMA>(u[0][l], g[0], madd::<FMA>(u[1][l], g[1], u[2][l] * g[2]));
        }
    }
    let w0 = s.w[0];
    for l in 0..L {
        let neq = madd::<FMA>(-w0 * rho[l], base[l], f[0][l]);
        f[0][l] = madd::<FMA>(-wp[l], neq, f[0][l]);
    }
    if force.is_some() {
        for l in 0..L {
            // c₀ = 0: only the even part −3 w₀ u·g.
            f[0][l] = madd::<FMA>(ke[l], -3.0 * w0 * ug[l], f[0][l]);
        }
    }
    each_pair!(Q, K => {
        let c = s.c[K];
        let w = s.w[K];
        let mut cu = [0.0f32; L];
        let mut even = [0.0f32; L];
        let mut odd = [0.0f32; L];
        for l in 0..L {
            cu[l] = c_dot(c, [u[0][l], u[1][l], u[2][l]]);
            let wr = w * rho[l];
            let sym = wr * madd::<FMA>(4.5 * cu[l], cu[l], base[l]);
            let (fa, fb) = (f[K][l], f[K + 1][l]);
            let neq_plus = madd::<FMA>(0.5, fa + fb, -sym);
            let neq_minus = madd::<FMA>(0.5, fa - fb, -3.0 * wr * cu[l]);
            even[l] = wp[l] * neq_plus;
            odd[l] = wm[l] * neq_minus;
        }
        if force.is_some() {
            // Source terms enter with the opposite sign of the relaxation.
            let cg = c_dot(c, g);
            for l in 0..L {
                let source = w * madd::<FMA>(9.0 * cu[l], cg, -3.0 * ug[l]);
                even[l] = madd::<FMA>(-ke[l], source, even[l]);
                odd[l] = madd::<FMA>(-ko[l], 3.0 * w * cg, odd[l]);
            }
        }
        for l in 0..L {
            f[K][l] = f[K][l] - even[l] - odd[l];
            f[K + 1][l] = f[K + 1][l] - even[l] + odd[l];
        }
    });
    (rho, u)
}

#[cfg(test)]
mod tests {
    use super::super::stencil::{D3Q19, D3Q27};
    use super::*;

    #[test]
    fn collision_conserves_mass_and_momentum() {
        let r = Relaxation {
            tau: 0.52,
            smagorinsky: 0.17,
            magic: 3.0 / 16.0,
        };
        let mut f = equilibrium(&D3Q19, 1.02, [0.05, -0.02, 0.01]);
        for (i, v) in f.iter_mut().enumerate() {
            *v *= 1.0 + 0.01 * ((i * 7 % 5) as f32 - 2.0);
        }
        let before = moments(&D3Q19, &f);
        collide::<19, false>(&D3Q19, &mut f, &r, None);
        let after = moments(&D3Q19, &f);
        assert!((before.0 - after.0).abs() < 1e-6);
        for a in 0..3 {
            assert!((before.1[a] - after.1[a]).abs() < 1e-6);
        }
    }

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

    /// Populations off equilibrium by a few per cent, different for every cell `seed`.
    fn perturbed<const Q: usize>(s: &Stencil<Q>, seed: usize) -> [f32; Q] {
        let t = seed as f32;
        let u = [0.06 * (0.3 * t).sin(), -0.03 + 0.01 * t.cos(), 0.02];
        let mut f = equilibrium(s, 1.0 + 0.01 * (0.7 * t).sin(), u);
        for (i, v) in f.iter_mut().enumerate() {
            *v *= 1.0 + 0.03 * (((i * 7 + seed * 3) % 11) as f32 / 10.0 - 0.5);
        }
        f
    }

    fn check_against_reference<const Q: usize>(s: &Stencil<Q>) {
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
            };
            for seed in 0..16 {
                let mut want = perturbed(s, seed);
                let mut got = want;
                reference(s, &mut want, &r, force);
                collide::<Q, false>(s, &mut got, &r, force);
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
        check_against_reference(&D3Q19);
        check_against_reference(&D3Q27);
    }

    fn check_lanes<const Q: usize, const FMA: bool>(s: &Stencil<Q>) {
        let r = Relaxation::for_viscosity(1e-3, 0.16);
        let force = Some([2e-5, 0.0, -1e-5]);
        let mut lanes = [[0.0f32; LANES]; Q];
        let mut cells = [[0.0f32; Q]; LANES];
        for l in 0..LANES {
            cells[l] = perturbed(s, l);
            for i in 0..Q {
                lanes[i][l] = cells[l][i];
            }
        }
        let (rho, u) = collide_lanes::<Q, LANES, FMA>(s, &mut lanes, &r, force);
        for l in 0..LANES {
            let (rho1, u1) = collide::<Q, FMA>(s, &mut cells[l], &r, force);
            assert_eq!(rho[l].to_bits(), rho1.to_bits());
            for a in 0..3 {
                assert_eq!(u[a][l].to_bits(), u1[a].to_bits());
            }
            for i in 0..Q {
                assert_eq!(
                    lanes[i][l].to_bits(),
                    cells[l][i].to_bits(),
                    "lane {l} direction {i}"
                );
            }
        }
    }

    /// The bulk path (8 lanes) and the boundary path (one cell) give the same bits, with and
    /// without fused multiply-adds (`f32::mul_add` is exact in software too).
    #[test]
    fn lanes_give_the_bits_of_the_one_cell_collision() {
        check_lanes::<19, false>(&D3Q19);
        check_lanes::<19, true>(&D3Q19);
        check_lanes::<27, false>(&D3Q27);
        check_lanes::<27, true>(&D3Q27);
    }

    #[test]
    fn equilibrium_has_its_density_and_momentum() {
        let u = [0.08, 0.03, -0.04];
        let feq = equilibrium(&D3Q27, 0.97, u);
        let (rho, j) = moments(&D3Q27, &feq);
        assert!((rho - 0.97).abs() < 1e-6);
        for a in 0..3 {
            assert!((j[a] - 0.97 * u[a]).abs() < 1e-6);
        }
    }
}
