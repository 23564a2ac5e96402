//! The collision: recursive regularised (the default) or two-relaxation-time (TRT) BGK, each
//! with a Smagorinsky subgrid model and Guo forcing.
//!
//! Why regularised: the tunnel runs at a car's Reynolds number, so its molecular viscosity is
//! nearly zero (τ → ½) while the stream moves at Mach 0.17. There TRT and BGK are linearly
//! unstable: their non-hydrodynamic (ghost) modes and the bulk part of the momentum flux
//! relax at a rate near 2, so they flip sign every step without decaying, and a uniform
//! stream fills with velocity noise of about 30 % of its speed (BENCHMARKS.md, "Freestream
//! noise"). The recursive regularised collision rebuilds each cell from its hydrodynamic
//! moments only (density, momentum, the deviatoric momentum flux and the third-order moments
//! tied to them), so those modes are reset every step and the stream stays quiet to 3e-4
//! of its speed at the same settings. Its price: the odd moments relax at rate 1, so a
//! bounce-back wall sits half-way only to first order in τ − ½ (Poiseuille is 0.1 % off at
//! 16 cells, a radius-4 sphere's drag 5-8 points further from Schiller–Naumann than TRT's).
//!
//! Why TRT is kept: it costs about what single-relaxation BGK costs, but the antisymmetric
//! rate is a free parameter. With the "magic" product Λ = (τ⁺ − ½)(τ⁻ − ½) = 3/16 the half-way
//! bounce-back wall sits exactly half a cell from the last fluid node for plane Poiseuille
//! flow, whatever the viscosity, which makes it the reference for the validation cases at
//! moderate viscosity (`aero validate --collision trt`).
//!
//! Why Smagorinsky: a car at the tunnel's Reynolds number is far from resolved on a voxel
//! grid; the subgrid eddy viscosity ν_t = (C_s Δ)² |S| raises the local relaxation time where
//! the strain is large, which keeps the under-resolved shear layers stable, and vanishes in
//! smooth flow. |S| comes locally from the non-equilibrium momentum flux Π⁽ⁿᵉᑫ⁾, so the model
//! needs no finite differences (Hou et al. 1996).

// Kernels index several per-direction arrays with one direction index.
#![allow(clippy::needless_range_loop)]

use super::stencil::Stencil;

/// Smallest antisymmetric relaxation rate. With Λ fixed, ω⁻ → 0 as the viscosity → 0, and
/// the odd non-equilibrium modes that inlets and walls excite then never decay; they pile up
/// at the boundaries and destabilise low-viscosity runs. Below this floor Λ is given up.
const OMEGA_MINUS_FLOOR: f32 = 0.5;

/// Which collision operator the lattice runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Collision {
    /// Two relaxation times with Λ = 3/16: bounce-back walls sit exactly half-way for any
    /// viscosity, but the stream is linearly unstable as ν → 0 at lattice speed 0.1.
    Trt,
    /// Recursive regularised, the default (see `regularised`): every non-hydrodynamic and
    /// bulk mode is reset each step, which keeps a low-viscosity stream quiet; walls then
    /// move a little with τ.
    #[default]
    Regularised,
}

impl Collision {
    /// Its name, as `aero validate --collision` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Collision::Trt => "trt",
            Collision::Regularised => "regularised",
        }
    }
}

/// Relaxation settings, lattice units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxation {
    /// Molecular relaxation time τ₀ = 3ν + ½ (> ½).
    pub tau: f32,
    /// Smagorinsky constant `C_s` (0 = no subgrid model; 0.1–0.2 is usual).
    pub smagorinsky: f32,
    /// TRT magic parameter Λ (3/16 places bounce-back walls exactly for Poiseuille flow).
    pub magic: f32,
    /// The collision operator.
    pub collision: Collision,
}

impl Relaxation {
    /// Relaxation for kinematic viscosity `nu` (cells²/step) with the given subgrid
    /// constant, the default collision and Λ = 3/16 (for TRT).
    pub fn for_viscosity(nu: f32, smagorinsky: f32) -> Self {
        Relaxation {
            tau: 3.0 * nu + 0.5,
            smagorinsky,
            magic: 3.0 / 16.0,
            collision: Collision::default(),
        }
    }

    /// The same settings with another collision operator.
    pub fn with(self, collision: Collision) -> Self {
        Relaxation { collision, ..self }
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
    // Π⁽ⁿᵉᑫ⁾ = Π − ρ/3 δ − ρuu, needed by the subgrid model and the regularised collision.
    let needs_neq = r.smagorinsky > 0.0 || r.collision == Collision::Regularised;
    let mut neq = [[0.0f32; L]; 6];
    if needs_neq {
        let third = lanes::mul(rho, lanes::splat(1.0 / 3.0));
        for a in 0..3 {
            neq[a] = lanes::sub(pi[a], lanes::madd::<L, FMA>(jj[a], u[a], third));
        }
        neq[3] = lanes::madd::<L, FMA>(lanes::neg(jj[0]), u[1], pi[3]);
        neq[4] = lanes::madd::<L, FMA>(lanes::neg(jj[0]), u[2], pi[4]);
        neq[5] = lanes::madd::<L, FMA>(lanes::neg(jj[1]), u[2], pi[5]);
    }
    // a = 2τ, the local relaxation time with the subgrid viscosity.
    let a = if r.smagorinsky > 0.0 {
        let smag = 18.0 * std::f32::consts::SQRT_2 * r.smagorinsky * r.smagorinsky;
        // |Π⁽ⁿᵉᑫ⁾| from the six independent components of the symmetric tensor.
        let [xx, yy, zz, xy, xz, yz] = neq;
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
        lanes::add(lanes::splat(r.tau), root)
    } else {
        lanes::splat(2.0 * r.tau)
    };
    if r.collision == Collision::Regularised {
        let hp = lanes::div(lanes::splat(1.0), a);
        regularised::<Q, L, FMA>(s, f, rho, u, neq, hp, force);
        return (rho, u);
    }
    let (hp, hm) = half_rates::<L, FMA>(a, r.magic);

    // Per-cell factors of E and O (see above), before the weight.
    let k1 = lanes::sub(lanes::sub(lanes::splat(1.0), hp), hm);
    let k2 = lanes::sub(hp, hm);
    // 1 − 3/2 u², the velocity-independent part of every symmetric equilibrium.
    let base = one_minus_kinetic::<L, FMA>(u);
    let hr = lanes::mul(hp, rho);
    let mut e0 = lanes::mul(lanes::add(hr, hr), base);
    let e2 = lanes::mul(lanes::splat(9.0), hr);
    let o1 = lanes::mul(lanes::splat(6.0), lanes::mul(hm, rho));
    let (mut ecg, mut ocg, mut src0) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
    if force.is_some() {
        let ke = lanes::sub(lanes::splat(1.0), hp);
        let ug = dot_const::<L, FMA>(u, g);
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

/// The recursive regularised collision (Malaspinas 2015; Coreixas et al. 2017) of `L` cells
/// with density `rho`, velocity `u`, non-equilibrium momentum flux `neq` (xx, yy, zz, xy, xz,
/// yz) and half rate `hp = ω/2`, written back through `f`.
///
/// Each cell's populations are rebuilt from their moments: the equilibrium up to the third
/// Hermite order the velocity set carries, the relaxed deviatoric non-equilibrium momentum
/// flux `P = (1 − ω) dev Π⁽ⁿᵉᑫ⁾`, and the third-order non-equilibrium that the
/// Chapman–Enskog expansion ties to it, `a_αβγ = u_α P_βγ + u_β P_αγ + u_γ P_αβ` (the
/// recursion). Every other non-equilibrium part is dropped each step: the ghost modes that
/// TRT and BGK leave undamped as ν → 0, and the bulk part (the trace of Π⁽ⁿᵉᑫ⁾), whose
/// undamped sound waves feed the instability of a fast stream at low viscosity (BENCHMARKS.md,
/// "Freestream noise"); the bulk viscosity becomes about 1/9 cell²/step.
///
/// A pair is `f_a' = E + O`, `f_b' = E − O`, with
/// `E = w (ρ (1 − 3/2 u²) + 9/2 ρ (c·u)² + 9/2 cc:P + (1 − h)(9 (c·u)(c·g) − 3 u·g))` and
/// `O = w (3 ρ c·u + Σ b_k H_k(c) + 3/2 c·g)`, where `H_ααβ = c_α² c_β − c_β/3` and the odd
/// force term has rate 1, which conserves momentum. `b_k` holds the third-order moments
/// `A_ααβ = ρ u_α² u_β + a_ααβ`: on D3Q27 `b = 27/2 A` (and `27 A_xyz` for `H_xyz`); on
/// D3Q19 the polynomials alias in pairs (`H_xxy` with `H_yzz`, ⟨H_xxy H_yzz⟩ = −1/27), so
/// `b₁ = 18 A₁ + 9 A₂`, `b₂ = 9 A₁ + 18 A₂`, which gives each of the pair its own moment exactly.
// Inlined like the TRT path, so that it is compiled with its caller's target features: out
// of line, `mul_add` became a call to the C library's `fmaf`, and the Windows build's
// drag then differed from Linux's in the seventh digit.
#[inline(always)]
fn regularised<const Q: usize, const L: usize, const FMA: bool>(
    s: &Stencil<Q>,
    f: &mut impl Slots<L>,
    rho: [f32; L],
    u: [[f32; L]; 3],
    neq: [[f32; L]; 6],
    hp: [f32; L],
    force: Option<[f32; 3]>,
) {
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
            b3[k] =
                lanes::madd::<L, FMA>(lanes::splat(18.0), a1, lanes::mul(lanes::splat(9.0), a2));
            b3[k + 1] =
                lanes::madd::<L, FMA>(lanes::splat(9.0), a1, lanes::mul(lanes::splat(18.0), a2));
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
}

/// `1 − 3/2 u²` of each lane.
#[inline(always)]
fn one_minus_kinetic<const L: usize, const FMA: bool>(u: [[f32; L]; 3]) -> [f32; L] {
    let usq = lanes::madd::<L, FMA>(u[1], u[1], lanes::mul(u[0], u[0]));
    let usq = lanes::madd::<L, FMA>(u[2], u[2], usq);
    lanes::madd::<L, FMA>(lanes::splat(-1.5), usq, lanes::splat(1.0))
}

/// `u·g` of each lane for one vector `g`.
#[inline(always)]
fn dot_const<const L: usize, const FMA: bool>(u: [[f32; L]; 3], g: [f32; 3]) -> [f32; L] {
    lanes::madd::<L, FMA>(
        u[0],
        lanes::splat(g[0]),
        lanes::madd::<L, FMA>(
            u[1],
            lanes::splat(g[1]),
            lanes::mul(u[2], lanes::splat(g[2])),
        ),
    )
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
    /// `acc + k·v` for a constant `k`: nothing for 0, an add or a subtract for ±1.
    #[inline(always)]
    pub fn add_const_scaled<const L: usize>(acc: [f32; L], k: f32, v: [f32; L]) -> [f32; L] {
        if k == 0.0 {
            acc
        } else if k == 1.0 {
            add(acc, v)
        } else if k == -1.0 {
            sub(acc, v)
        } else {
            map2(acc, v, |x, y| x + k * y)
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
            collision: Collision::Trt,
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
                collision: Collision::Trt,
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

    fn check_lanes<const Q: usize, const FMA: bool>(s: &Stencil<Q>, collision: Collision) {
        let r = Relaxation::for_viscosity(1e-3, 0.16).with(collision);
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
        for collision in [Collision::Trt, Collision::Regularised] {
            check_lanes::<19, false>(&D3Q19, collision);
            check_lanes::<19, true>(&D3Q19, collision);
            check_lanes::<27, false>(&D3Q27, collision);
            check_lanes::<27, true>(&D3Q27, collision);
        }
    }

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
    fn check_regularised<const Q: usize>(s: &Stencil<Q>) {
        for force in [None, Some([1e-4, -2e-5, 3e-5])] {
            let r = Relaxation::for_viscosity(1e-3, 0.0).with(Collision::Regularised);
            for seed in 0..8 {
                let f_in = perturbed(s, seed);
                let mut f = f_in;
                let (rho, u) = collide::<Q, false>(s, &mut f, &r, force);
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
        check_regularised(&D3Q19);
        check_regularised(&D3Q27);
    }

    /// A uniform stream in the regularised collision's own equilibrium stays where it is.
    #[test]
    fn regularised_collision_leaves_its_equilibrium_alone() {
        let r = Relaxation::for_viscosity(1e-6, 0.16).with(Collision::Regularised);
        let mut f = equilibrium(&D3Q19, 1.0, [0.1, 0.02, -0.01]);
        collide::<19, false>(&D3Q19, &mut f, &r, None);
        let once = f;
        collide::<19, false>(&D3Q19, &mut f, &r, None);
        for i in 0..19 {
            assert!((f[i] - once[i]).abs() < 1e-7, "direction {i}");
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
