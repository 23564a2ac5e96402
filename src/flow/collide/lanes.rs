//! Operations over `L` lanes (cells side by side), one statement each, so that each is one
//! SIMD instruction once the compiler unrolls the lane loop.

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
pub fn madd<const L: usize, const FMA: bool>(a: [f32; L], b: [f32; L], c: [f32; L]) -> [f32; L] {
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
