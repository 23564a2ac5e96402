//! Operations over `L` lanes (cells side by side), one statement each.
//!
//! In the AVX2 + FMA kernel (`FMA`) with 8 lanes each operation is one explicit 256-bit
//! instruction. Left to itself, the compiler's vectoriser rebuilt some of these lane loops as
//! 128-bit halves with extracts and extra spills (the edge pairs of the regularised
//! collision); written out, the bench box steps 7 % (D3Q19) and 21 % (D3Q27) faster with the
//! same bits, since each operation is one IEEE operation either way (BENCHMARKS.md, "Lane
//! operations"). Every other kernel and lane count takes the plain lane loops.

use super::madd as madd1;

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{
    __m256, _mm256_add_ps, _mm256_div_ps, _mm256_fmadd_ps, _mm256_max_ps, _mm256_mul_ps,
    _mm256_set1_ps, _mm256_sqrt_ps, _mm256_sub_ps, _mm256_xor_ps,
};

/// Whether lanes `L` of kernel `FMA` run as explicit 256-bit instructions.
// Only the x86-64 lane operations ask.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
const fn wide<const L: usize, const FMA: bool>() -> bool {
    cfg!(target_arch = "x86_64") && FMA && L == 8
}

/// The 8 lanes of `a` as one register (`L` = 8, checked by [`wide`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn reg<const L: usize>(a: [f32; L]) -> __m256 {
    // A constant test, folded away where it holds.
    assert_eq!(L, 8, "a 256-bit register holds 8 lanes");
    // SAFETY: `[f32; 8]` and `__m256` are both 32 bytes of 8 floats; the read is unaligned.
    unsafe { std::mem::transmute_copy(&a) }
}

/// The lanes of register `r` (`L` = 8).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn unreg<const L: usize>(r: __m256) -> [f32; L] {
    assert_eq!(L, 8, "a 256-bit register holds 8 lanes");
    // SAFETY: as in `reg`, with `L` = 8 just checked.
    unsafe { std::mem::transmute_copy(&r) }
}

/// Lane-wise binary operations: the scalar `op` in every lane, or the 256-bit instruction
/// `wide_op` where [`wide`] holds.
macro_rules! binary {
    ($(#[$doc:meta])* $name:ident, $wide_op:ident, |$x:ident, $y:ident| $op:expr) => {
        $(#[$doc])*
        #[inline(always)]
        pub fn $name<const L: usize, const FMA: bool>(a: [f32; L], b: [f32; L]) -> [f32; L] {
            #[cfg(target_arch = "x86_64")]
            if wide::<L, FMA>() {
                // SAFETY: lane operations with `FMA` run only inside the AVX2 + FMA
                // collision, which `collide_lanes` enters after checking that the CPU has
                // those features.
                return unreg(unsafe { $wide_op(reg(a), reg(b)) });
            }
            let mut r = [0.0f32; L];
            for l in 0..L {
                let ($x, $y) = (a[l], b[l]);
                r[l] = $op;
            }
            r
        }
    };
}

binary!(
    /// `a + b`.
    add, _mm256_add_ps, |x, y| x + y
);
binary!(
    /// `a − b`.
    sub, _mm256_sub_ps, |x, y| x - y
);
binary!(
    /// `a · b`.
    mul, _mm256_mul_ps, |x, y| x * y
);
binary!(
    /// `a / b`.
    div, _mm256_div_ps, |x, y| x / y
);
binary!(
    /// The lane-wise `a > b ? a : b`, with `b` where `a` is NaN (what `maxps` does).
    max, _mm256_max_ps, |x, y| if x > y { x } else { y }
);

/// `v` in every lane.
#[inline(always)]
pub fn splat<const L: usize>(v: f32) -> [f32; L] {
    [v; L]
}

/// `−a` (the sign bit flipped).
#[inline(always)]
pub fn neg<const L: usize, const FMA: bool>(a: [f32; L]) -> [f32; L] {
    #[cfg(target_arch = "x86_64")]
    if wide::<L, FMA>() {
        // SAFETY: as in `binary!`.
        return unreg(unsafe { _mm256_xor_ps(reg(a), _mm256_set1_ps(-0.0)) });
    }
    a.map(|v| -v)
}

/// `√a`.
#[inline(always)]
pub fn sqrt<const L: usize, const FMA: bool>(a: [f32; L]) -> [f32; L] {
    #[cfg(target_arch = "x86_64")]
    if wide::<L, FMA>() {
        // SAFETY: as in `binary!`.
        return unreg(unsafe { _mm256_sqrt_ps(reg(a)) });
    }
    a.map(f32::sqrt)
}

/// `a·b + c`, fused when `FMA`.
#[inline(always)]
pub fn madd<const L: usize, const FMA: bool>(a: [f32; L], b: [f32; L], c: [f32; L]) -> [f32; L] {
    #[cfg(target_arch = "x86_64")]
    if wide::<L, FMA>() {
        // SAFETY: as in `binary!`.
        return unreg(unsafe { _mm256_fmadd_ps(reg(a), reg(b), reg(c)) });
    }
    let mut r = [0.0f32; L];
    for l in 0..L {
        r[l] = madd1::<FMA>(a[l], b[l], c[l]);
    }
    r
}

/// The lane-wise `a > b ? a : b`, with `b` where `a` is NaN.
#[inline(always)]
pub fn max_or<const L: usize, const FMA: bool>(a: [f32; L], b: f32) -> [f32; L] {
    max::<L, FMA>(a, splat(b))
}

/// `acc + c·v` for a lattice velocity component `c` ∈ {−1, 0, 1}: nothing for 0.
#[inline(always)]
pub fn add_scaled<const L: usize, const FMA: bool>(acc: [f32; L], c: i32, v: [f32; L]) -> [f32; L] {
    match c {
        0 => acc,
        1 => add::<L, FMA>(acc, v),
        -1 => sub::<L, FMA>(acc, v),
        _ => madd::<L, false>(splat(c as f32), v, acc),
    }
}

/// `c·u` for one lattice velocity, skipping the zero components.
#[inline(always)]
pub fn c_dot<const L: usize, const FMA: bool>(c: [i32; 3], u: [[f32; L]; 3]) -> [f32; L] {
    let mut s: Option<[f32; L]> = None;
    for a in 0..3 {
        s = match (s, c[a]) {
            (_, 0) => s,
            (None, 1) => Some(u[a]),
            (None, k) => Some(mul::<L, FMA>(splat(k as f32), u[a])),
            (Some(acc), k) => Some(add_scaled::<L, FMA>(acc, k, u[a])),
        };
    }
    s.unwrap_or([0.0; L])
}
