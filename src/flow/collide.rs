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

/// Collides one cell's populations in place under body force `force` (per unit volume,
/// lattice units; use zeros for none). Returns the density and the velocity
/// `u = (Σ f c + F/2) / ρ` of the cell before collision.
#[inline(always)]
pub fn collide<const Q: usize>(
    s: &Stencil<Q>,
    f: &mut [f32; Q],
    r: &Relaxation,
    force: Option<[f32; 3]>,
) -> (f32, [f32; 3]) {
    let (rho, j) = moments(s, f);
    let inv = 1.0 / rho;
    let half = force.map_or([0.0; 3], |g| [0.5 * g[0], 0.5 * g[1], 0.5 * g[2]]);
    let u = [
        (j[0] + half[0]) * inv,
        (j[1] + half[1]) * inv,
        (j[2] + half[2]) * inv,
    ];
    let feq = equilibrium(s, rho, u);

    let tau = if r.smagorinsky > 0.0 {
        // |Π⁽ⁿᵉᑫ⁾| from the six independent components of the symmetric tensor.
        let mut p = [0.0f32; 6];
        for i in 1..Q {
            let d = f[i] - feq[i];
            let c = s.c[i];
            let (cx, cy, cz) = (c[0] as f32, c[1] as f32, c[2] as f32);
            p[0] += d * cx * cx;
            p[1] += d * cy * cy;
            p[2] += d * cz * cz;
            p[3] += d * cx * cy;
            p[4] += d * cx * cz;
            p[5] += d * cy * cz;
        }
        let q = p[0] * p[0]
            + p[1] * p[1]
            + p[2] * p[2]
            + 2.0 * (p[3] * p[3] + p[4] * p[4] + p[5] * p[5]);
        // τ = ½ (τ₀ + √(τ₀² + 18 √2 C² |Π| / ρ)), from ν₀ + (CΔ)²|S| = c_s²(τ − ½).
        let c2 = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        0.5 * (r.tau + (r.tau * r.tau + c2 * q.sqrt() * inv).sqrt())
    } else {
        r.tau
    };
    let omega_plus = 1.0 / tau;
    let omega_minus = (1.0 / (0.5 + r.magic / (tau - 0.5))).max(OMEGA_MINUS_FLOOR);

    f[0] -= omega_plus * (f[0] - feq[0]);
    let mut k = 1;
    while k < Q {
        let (a, b) = (k, k + 1);
        let neq_plus = 0.5 * ((f[a] - feq[a]) + (f[b] - feq[b]));
        let neq_minus = 0.5 * ((f[a] - feq[a]) - (f[b] - feq[b]));
        f[a] -= omega_plus * neq_plus + omega_minus * neq_minus;
        f[b] -= omega_plus * neq_plus - omega_minus * neq_minus;
        k += 2;
    }

    if let Some(g) = force {
        // Guo et al. (2002) source, split into its even and odd parts so each part is
        // weighted by its own relaxation rate.
        let ug = u[0] * g[0] + u[1] * g[1] + u[2] * g[2];
        let (ke, ko) = (1.0 - 0.5 * omega_plus, 1.0 - 0.5 * omega_minus);
        for i in 0..Q {
            let cu = dot(s.c[i], u);
            let cg = dot(s.c[i], g);
            let even = s.w[i] * (9.0 * cu * cg - 3.0 * ug);
            let odd = s.w[i] * 3.0 * cg;
            f[i] += ke * even + ko * odd;
        }
    }
    (rho, u)
}

/// Cells collided side by side by [`collide_lanes`]: each operation runs over `LANES`
/// neighbouring cells, which the compiler turns into SIMD instructions.
pub const LANES: usize = 8;

/// [`collide`] without body force for `LANES` cells at once; `f[i][l]` is population `i`
/// of cell `l`. Same arithmetic per cell as the scalar path, so results agree to the bit
/// with it.
#[inline(always)]
pub fn collide_lanes<const Q: usize>(s: &Stencil<Q>, f: &mut [[f32; LANES]; Q], r: &Relaxation) {
    const L: usize = LANES;
    let mut rho = [0.0f32; L];
    let mut j = [[0.0f32; L]; 3];
    for i in 0..Q {
        for l in 0..L {
            rho[l] += f[i][l];
        }
        for a in 0..3 {
            let c = s.c[i][a] as f32;
            if c != 0.0 {
                for l in 0..L {
                    j[a][l] += f[i][l] * c;
                }
            }
        }
    }
    let mut inv = [0.0f32; L];
    let mut u = [[0.0f32; L]; 3];
    let mut usq = [0.0f32; L];
    for l in 0..L {
        inv[l] = 1.0 / rho[l];
        for a in 0..3 {
            u[a][l] = j[a][l] * inv[l];
        }
        usq[l] = 1.5 * (u[0][l] * u[0][l] + u[1][l] * u[1][l] + u[2][l] * u[2][l]);
    }
    let mut feq = [[0.0f32; L]; Q];
    for i in 0..Q {
        let c = s.c[i];
        for l in 0..L {
            let cu = 3.0 * (c[0] as f32 * u[0][l] + c[1] as f32 * u[1][l] + c[2] as f32 * u[2][l]);
            feq[i][l] = s.w[i] * rho[l] * (1.0 + cu + 0.5 * cu * cu - usq[l]);
        }
    }
    let mut tau = [r.tau; L];
    if r.smagorinsky > 0.0 {
        let mut p = [[0.0f32; L]; 6];
        for i in 1..Q {
            let c = s.c[i];
            let (cx, cy, cz) = (c[0] as f32, c[1] as f32, c[2] as f32);
            let k = [cx * cx, cy * cy, cz * cz, cx * cy, cx * cz, cy * cz];
            for l in 0..L {
                let d = f[i][l] - feq[i][l];
                for m in 0..6 {
                    p[m][l] += d * k[m];
                }
            }
        }
        let c2 = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        for l in 0..L {
            let q = p[0][l] * p[0][l]
                + p[1][l] * p[1][l]
                + p[2][l] * p[2][l]
                + 2.0 * (p[3][l] * p[3][l] + p[4][l] * p[4][l] + p[5][l] * p[5][l]);
            tau[l] = 0.5 * (r.tau + (r.tau * r.tau + c2 * q.sqrt() * inv[l]).sqrt());
        }
    }
    let mut wp = [0.0f32; L];
    let mut wm = [0.0f32; L];
    for l in 0..L {
        wp[l] = 1.0 / tau[l];
        wm[l] = (1.0 / (0.5 + r.magic / (tau[l] - 0.5))).max(OMEGA_MINUS_FLOOR);
    }
    for l in 0..L {
        f[0][l] -= wp[l] * (f[0][l] - feq[0][l]);
    }
    let mut k = 1;
    while k < Q {
        let (a, b) = (k, k + 1);
        for l in 0..L {
            let neq_plus = 0.5 * ((f[a][l] - feq[a][l]) + (f[b][l] - feq[b][l]));
            let neq_minus = 0.5 * ((f[a][l] - feq[a][l]) - (f[b][l] - feq[b][l]));
            f[a][l] -= wp[l] * neq_plus + wm[l] * neq_minus;
            f[b][l] -= wp[l] * neq_plus - wm[l] * neq_minus;
        }
        k += 2;
    }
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
        collide(&D3Q19, &mut f, &r, None);
        let after = moments(&D3Q19, &f);
        assert!((before.0 - after.0).abs() < 1e-6);
        for a in 0..3 {
            assert!((before.1[a] - after.1[a]).abs() < 1e-6);
        }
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
