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

/// Where a collision finds its cells' populations: direction `i` of `L` cells side by side.
/// The collision reads every direction once for the moments, and later reads each pair
/// of opposite directions again just before it writes that pair back; so an implementation
/// may write a pair into the very slots it read it from (the AA pattern does), and reading
/// them again costs a load, not a spill.
pub trait Slots<const L: usize> {
    /// The populations of direction `i`.
    fn load(&self, i: usize) -> [f32; L];
    /// Replaces the populations of direction `i`.
    fn store(&mut self, i: usize, v: [f32; L]);
}

impl<const Q: usize, const L: usize> Slots<L> for [[f32; L]; Q] {
    #[inline(always)]
    fn load(&self, i: usize) -> [f32; L] {
        self[i]
    }
    #[inline(always)]
    fn store(&mut self, i: usize, v: [f32; L]) {
        self[i] = v;
    }
}

/// Half the two TRT rates, `(ω⁺/2, ω⁻/2)`, from `a = 2τ`, with one division:
/// ω⁺/2 = 1/a and ω⁻/2 = (τ − ½)/(τ − ½ + 2Λ) = (a − 1)/d with d = a − 1 + 4Λ, so both
/// are quotients by `a·d`. ω⁻ is floored at [`OMEGA_MINUS_FLOOR`] as compare-and-select,
/// which vectorises; NaN gives the floor, as `f32::max` would.
#[inline(always)]
fn half_rates<const L: usize, const FMA: bool>(a: [f32; L], magic: f32) -> ([f32; L], [f32; L]) {
    let am1 = lanes::sub(a, lanes::splat(1.0));
    let d = lanes::add(am1, lanes::splat(4.0 * magic));
    let r = lanes::div(lanes::splat(1.0), lanes::mul(a, d));
    let hm = lanes::mul(lanes::mul(am1, a), r);
    (lanes::mul(d, r), lanes::max_or(hm, 0.5 * OMEGA_MINUS_FLOOR))
}

/// [`collide`] for `L` cells at once, reading and writing through `f` ([`Slots`]).
/// Returns each cell's density and velocity before collision.
///
/// Directions `2k − 1` and `2k` are opposite, so the moments come from the pair sums
/// `f_a + f_b` (density, momentum flux Π) and differences `f_a − f_b` (momentum). The
/// equilibrium is never stored: Π⁽ⁿᵉᑫ⁾ = Π − ρ/3 δ − ρuu in closed form, and the TRT update
/// of a pair, with `h± = ω±/2`, is
///
/// `f_a' = k₁ f_a − k₂ f_b + E + O`,  `f_b' = k₁ f_b − k₂ f_a + E − O`,
///
/// `k₁ = 1 − h⁺ − h⁻`, `k₂ = h⁺ − h⁻`, where `E = ω⁺ f⁺ᵉᑫ` plus the even force term and
/// `O = ω⁻ f⁻ᵉᑫ` plus the odd one (Guo et al. 2002, each part weighted by its own rate):
/// `E = w (2h⁺ρ(1 − 3/2 u²) − 3 (1 − h⁺) u·g + 9 h⁺ ρ (c·u)² + 9 (1 − h⁺)(c·g)(c·u))` and
/// `O = w (6 h⁻ ρ c·u + 3 (1 − h⁻) c·g)`. The per-cell factors of `E` and `O` are formed
/// once per weight, so a pair costs a few multiply-adds. Every branch depends on the
/// stencil or the settings (constants for all cells), none on the data.
#[inline(always)]
pub fn collide_lanes<const Q: usize, const L: usize, const FMA: bool>(
    s: &Stencil<Q>,
    f: &mut impl Slots<L>,
    r: &Relaxation,
    force: Option<[f32; 3]>,
) -> ([f32; L], [[f32; L]; 3]) {
    // Moments from the pair sums and differences. Every statement below is one operation
    // over all lanes (see `lanes`), so each becomes one SIMD instruction.
    let mut rho = f.load(0);
    let mut j = [[0.0f32; L]; 3];
    // Π in the order xx, yy, zz, xy, xz, yz.
    let mut pi = [[0.0f32; L]; 6];
    each_pair!(Q, K => {
        let c = s.c[K];
        let (fa, fb) = (f.load(K), f.load(K + 1));
        let plus = lanes::add(fa, fb);
        let minus = lanes::sub(fa, fb);
        rho = lanes::add(rho, plus);
        for a in 0..3 {
            j[a] = lanes::add_scaled(j[a], c[a], minus);
            // c_a² is 0 or 1.
            pi[a] = lanes::add_scaled(pi[a], c[a] * c[a], plus);
        }
        pi[3] = lanes::add_scaled(pi[3], c[0] * c[1], plus);
        pi[4] = lanes::add_scaled(pi[4], c[0] * c[2], plus);
        pi[5] = lanes::add_scaled(pi[5], c[1] * c[2], plus);
    });
    // The branches on the force and the subgrid model are the same for every cell.
    let g = force.unwrap_or([0.0; 3]);
    let inv = lanes::div(lanes::splat(1.0), rho);
    // ρu = Σ f c + F/2.
    let mut jj = j;
    if force.is_some() {
        for a in 0..3 {
            jj[a] = lanes::add(j[a], lanes::splat(0.5 * g[a]));
        }
    }
    let u = [
        lanes::mul(jj[0], inv),
        lanes::mul(jj[1], inv),
        lanes::mul(jj[2], inv),
    ];
    let (hp, hm) = if r.smagorinsky > 0.0 {
        let smag = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        // |Π⁽ⁿᵉᑫ⁾| from the six independent components of the symmetric tensor.
        let third = lanes::mul(rho, lanes::splat(1.0 / 3.0));
        let diag = |a: usize| lanes::sub(pi[a], lanes::madd::<L, FMA>(jj[a], u[a], third));
        let (xx, yy, zz) = (diag(0), diag(1), diag(2));
        let xy = lanes::madd::<L, FMA>(lanes::neg(jj[0]), u[1], pi[3]);
        let xz = lanes::madd::<L, FMA>(lanes::neg(jj[0]), u[2], pi[4]);
        let yz = lanes::madd::<L, FMA>(lanes::neg(jj[1]), u[2], pi[5]);
        let off = lanes::madd::<L, FMA>(xy, xy, lanes::madd::<L, FMA>(xz, xz, lanes::mul(yz, yz)));
        let off2 = lanes::add(off, off);
        let q = lanes::madd::<L, FMA>(
            xx,
            xx,
            lanes::madd::<L, FMA>(yy, yy, lanes::madd::<L, FMA>(zz, zz, off2)),
        );
        // 2τ = τ₀ + √(τ₀² + 18 √2 C² |Π| / ρ), from ν₀ + (CΔ)²|S| = c_s²(τ − ½).
        let x = lanes::mul(lanes::splat(smag), lanes::sqrt(q));
        let root = lanes::sqrt(lanes::madd::<L, FMA>(x, inv, lanes::splat(r.tau * r.tau)));
        half_rates::<L, FMA>(lanes::add(lanes::splat(r.tau), root), r.magic)
    } else {
        half_rates::<L, FMA>(lanes::splat(2.0 * r.tau), r.magic)
    };

    // Per-cell factors of E and O (see above), before the weight.
    let k1 = lanes::sub(lanes::sub(lanes::splat(1.0), hp), hm);
    let k2 = lanes::sub(hp, hm);
    // 1 − 3/2 u², the velocity-independent part of every symmetric equilibrium.
    let usq = lanes::madd::<L, FMA>(u[1], u[1], lanes::mul(u[0], u[0]));
    let usq = lanes::madd::<L, FMA>(u[2], u[2], usq);
    let base = lanes::madd::<L, FMA>(lanes::splat(-1.5), usq, lanes::splat(1.0));
    let hr = lanes::mul(hp, rho);
    let mut e0 = lanes::mul(lanes::add(hr, hr), base);
    let e2 = lanes::mul(lanes::splat(9.0), hr);
    let o1 = lanes::mul(lanes::splat(6.0), lanes::mul(hm, rho));
    let (mut ecg, mut ocg, mut src0) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
    if force.is_some() {
        let ke = lanes::sub(lanes::splat(1.0), hp);
        let ug = lanes::madd::<L, FMA>(
            u[0],
            lanes::splat(g[0]),
            lanes::madd::<L, FMA>(
                u[1],
                lanes::splat(g[1]),
                lanes::mul(u[2], lanes::splat(g[2])),
            ),
        );
        src0 = lanes::mul(lanes::splat(-3.0), lanes::mul(ke, ug));
        e0 = lanes::add(e0, src0);
        ecg = lanes::mul(lanes::splat(9.0), ke);
        ocg = lanes::mul(lanes::splat(3.0), lanes::sub(lanes::splat(1.0), hm));
    }
    // c₀ = 0: f₀' = f₀ − ω⁺ (f₀ − w₀ ρ (1 − 3/2 u²)) + w₀ (the even force term). The rest
    // weight is large, so this direction relaxes its non-equilibrium part: the pair form's
    // sum of large terms would cost it several roundings of 2 w₀.
    let w0 = s.w[0];
    let f0 = f.load(0);
    let neq0 = lanes::madd::<L, FMA>(lanes::mul(lanes::splat(-w0), rho), base, f0);
    let mut out0 = lanes::madd::<L, FMA>(lanes::neg(lanes::add(hp, hp)), neq0, f0);
    if force.is_some() {
        out0 = lanes::madd::<L, FMA>(lanes::splat(w0), src0, out0);
    }
    f.store(0, out0);
    each_pair!(Q, K => {
        let c = s.c[K];
        let w = lanes::splat(s.w[K]);
        let cu = lanes::c_dot(c, u);
        let (e, o);
        // The force branch outside the lane loops: one inside keeps them scalar.
        if force.is_some() {
            let wcg = lanes::splat(s.w[K] * c_dot(c, g));
            let inner = lanes::madd::<L, FMA>(lanes::mul(w, e2), cu, lanes::mul(wcg, ecg));
            e = lanes::madd::<L, FMA>(inner, cu, lanes::mul(w, e0));
            o = lanes::madd::<L, FMA>(lanes::mul(w, o1), cu, lanes::mul(wcg, ocg));
        } else {
            e = lanes::madd::<L, FMA>(lanes::mul(lanes::mul(w, e2), cu), cu, lanes::mul(w, e0));
            o = lanes::mul(lanes::mul(w, o1), cu);
        }
        let (ep, em) = (lanes::add(e, o), lanes::sub(e, o));
        let (fa, fb) = (f.load(K), f.load(K + 1));
        let nk2 = lanes::neg(k2);
        f.store(K, lanes::madd::<L, FMA>(k1, fa, lanes::madd::<L, FMA>(nk2, fb, ep)));
        f.store(K + 1, lanes::madd::<L, FMA>(k1, fb, lanes::madd::<L, FMA>(nk2, fa, em)));
    });
    (rho, u)
}

/// Operations over `L` lanes, one statement each, so that each is one SIMD instruction.
mod lanes {
    use super::madd as madd1;

    #[inline(always)]
    pub fn splat<const L: usize>(v: f32) -> [f32; L] {
        [v; L]
    }
    #[inline(always)]
    fn map2<const L: usize>(a: [f32; L], b: [f32; L], op: impl Fn(f32, f32) -> f32) -> [f32; L] {
        let mut r = [0.0f32; L];
        for l in 0..L {
            r[l] = op(a[l], b[l]);
        }
        r
    }
    #[inline(always)]
    pub fn add<const L: usize>(a: [f32; L], b: [f32; L]) -> [f32; L] {
        map2(a, b, |x, y| x + y)
    }
    #[inline(always)]
    pub fn sub<const L: usize>(a: [f32; L], b: [f32; L]) -> [f32; L] {
        map2(a, b, |x, y| x - y)
    }
    #[inline(always)]
    pub fn mul<const L: usize>(a: [f32; L], b: [f32; L]) -> [f32; L] {
        map2(a, b, |x, y| x * y)
    }
    #[inline(always)]
    pub fn div<const L: usize>(a: [f32; L], b: [f32; L]) -> [f32; L] {
        map2(a, b, |x, y| x / y)
    }
    #[inline(always)]
    pub fn neg<const L: usize>(a: [f32; L]) -> [f32; L] {
        let mut r = a;
        for v in r.iter_mut() {
            *v = -*v;
        }
        r
    }
    #[inline(always)]
    pub fn sqrt<const L: usize>(a: [f32; L]) -> [f32; L] {
        let mut r = a;
        for v in r.iter_mut() {
            *v = v.sqrt();
        }
        r
    }
    /// `a·b + c`, fused when `FMA`.
    #[inline(always)]
    pub fn madd<const L: usize, const FMA: bool>(
        a: [f32; L],
        b: [f32; L],
        c: [f32; L],
    ) -> [f32; L] {
        let mut r = [0.0f32; L];
        for l in 0..L {
            r[l] = madd1::<FMA>(a[l], b[l], c[l]);
        }
        r
    }
    /// The lane-wise `a > b ? a : b`, with `b` where `a` is NaN.
    #[inline(always)]
    pub fn max_or<const L: usize>(a: [f32; L], b: f32) -> [f32; L] {
        let mut r = a;
        for v in r.iter_mut() {
            *v = if *v > b { *v } else { b };
        }
        r
    }
    /// `acc + c·v` for a lattice velocity component `c` ∈ {−1, 0, 1}: nothing for 0.
    #[inline(always)]
    pub fn add_scaled<const L: usize>(acc: [f32; L], c: i32, v: [f32; L]) -> [f32; L] {
        match c {
            0 => acc,
            1 => add(acc, v),
            -1 => sub(acc, v),
            _ => map2(acc, v, |x, y| x + c as f32 * y),
        }
    }
    /// `c·u` for one lattice velocity, skipping the zero components.
    #[inline(always)]
    pub fn c_dot<const L: usize>(c: [i32; 3], u: [[f32; L]; 3]) -> [f32; L] {
        let mut s: Option<[f32; L]> = None;
        for a in 0..3 {
            s = match (s, c[a]) {
                (_, 0) => s,
                (None, 1) => Some(u[a]),
                (None, k) => Some(map2(u[a], u[a], |x, _| k as f32 * x)),
                (Some(acc), k) => Some(add_scaled(acc, k, u[a])),
            };
        }
        s.unwrap_or([0.0; L])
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
