//! Discrete velocity sets (D3Q19, D3Q27): directions, weights and opposites.

/// A discrete velocity set of `Q` directions. Directions `2k − 1` and `2k` are opposite
/// (the collision pairs them that way).
#[derive(Debug)]
pub struct Stencil<const Q: usize> {
    /// Name, as written in configuration (`"d3q19"`).
    pub name: &'static str,
    /// Lattice velocities `c_i` in cells per step; `c[0]` is the rest direction.
    pub c: [[i32; 3]; Q],
    /// Weights `w_i` (sum 1).
    pub w: [f32; Q],
    /// Index of `−c_i`.
    pub opp: [usize; Q],
}

/// A velocity set known at compile time.
pub trait VelocitySet<const Q: usize>: Send + Sync + 'static {
    /// Its directions and weights.
    fn stencil() -> &'static Stencil<Q>;
}

/// The D3Q19 set as a type.
#[derive(Debug, Clone, Copy)]
pub struct SetQ19;
impl VelocitySet<19> for SetQ19 {
    #[inline(always)]
    fn stencil() -> &'static Stencil<19> {
        &D3Q19
    }
}

/// The D3Q27 set as a type.
#[derive(Debug, Clone, Copy)]
pub struct SetQ27;
impl VelocitySet<27> for SetQ27 {
    #[inline(always)]
    fn stencil() -> &'static Stencil<27> {
        &D3Q27
    }
}

/// Speed of sound squared, cells²/step² (`1/3` for both sets).
pub const CS2: f32 = 1.0 / 3.0;

const fn opposite<const Q: usize>(c: &[[i32; 3]; Q]) -> [usize; Q] {
    let mut opp = [0; Q];
    let mut i = 0;
    while i < Q {
        let mut j = 0;
        while j < Q {
            if c[j][0] == -c[i][0] && c[j][1] == -c[i][1] && c[j][2] == -c[i][2] {
                opp[i] = j;
            }
            j += 1;
        }
        i += 1;
    }
    opp
}

const C19: [[i32; 3]; 19] = [
    [0, 0, 0],
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
    [1, 1, 0],
    [-1, -1, 0],
    [1, -1, 0],
    [-1, 1, 0],
    [1, 0, 1],
    [-1, 0, -1],
    [1, 0, -1],
    [-1, 0, 1],
    [0, 1, 1],
    [0, -1, -1],
    [0, 1, -1],
    [0, -1, 1],
];
const W19: [f32; 19] = {
    let mut w = [1.0 / 36.0; 19];
    w[0] = 1.0 / 3.0;
    let mut i = 1;
    while i < 7 {
        w[i] = 1.0 / 18.0;
        i += 1;
    }
    w
};
const OPP19: [usize; 19] = opposite(&C19);

const C27: [[i32; 3]; 27] = {
    // Rest, then the 18 directions of D3Q19 in the same order, then the 8 corners.
    let mut c = [[0; 3]; 27];
    let mut i = 0;
    while i < 19 {
        c[i] = C19[i];
        i += 1;
    }
    let corners = [
        [1, 1, 1],
        [-1, -1, -1],
        [1, 1, -1],
        [-1, -1, 1],
        [1, -1, 1],
        [-1, 1, -1],
        [-1, 1, 1],
        [1, -1, -1],
    ];
    let mut k = 0;
    while k < 8 {
        c[19 + k] = corners[k];
        k += 1;
    }
    c
};
const W27: [f32; 27] = {
    let mut w = [0.0; 27];
    let mut i = 0;
    while i < 27 {
        let n = C27[i][0].abs() + C27[i][1].abs() + C27[i][2].abs();
        w[i] = match n {
            0 => 8.0 / 27.0,
            1 => 2.0 / 27.0,
            2 => 1.0 / 54.0,
            _ => 1.0 / 216.0,
        };
        i += 1;
    }
    w
};
const OPP27: [usize; 27] = opposite(&C27);

/// The 19-velocity set: rest, 6 faces, 12 edges.
pub static D3Q19: Stencil<19> = Stencil {
    name: "d3q19",
    c: C19,
    w: W19,
    opp: OPP19,
};

/// The 27-velocity set: D3Q19 plus the 8 corners (better isotropy, 40 % more memory traffic).
pub static D3Q27: Stencil<27> = Stencil {
    name: "d3q27",
    c: C27,
    w: W27,
    opp: OPP27,
};

#[cfg(test)]
mod tests {
    use super::*;

    /// Lattice isotropy up to second order: Σw = 1, Σw c = 0, Σw c_a c_b = c_s² δ_ab.
    fn check<const Q: usize>(s: &Stencil<Q>) {
        {
            let sum: f32 = s.w.iter().sum();
            assert!((sum - 1.0).abs() < 1e-6, "{}", s.name);
            for a in 0..3 {
                let m1: f32 = (0..Q).map(|i| s.w[i] * s.c[i][a] as f32).sum();
                assert!(m1.abs() < 1e-7);
                for b in 0..3 {
                    let m2: f32 = (0..Q)
                        .map(|i| s.w[i] * (s.c[i][a] * s.c[i][b]) as f32)
                        .sum();
                    let want = if a == b { CS2 } else { 0.0 };
                    assert!((m2 - want).abs() < 1e-6, "{} {a}{b}", s.name);
                }
            }
            for i in 0..Q {
                assert_eq!(s.opp[s.opp[i]], i);
                if i > 0 {
                    assert_eq!(s.opp[i], if i % 2 == 1 { i + 1 } else { i - 1 });
                }
                for a in 0..3 {
                    assert_eq!(s.c[s.opp[i]][a], -s.c[i][a]);
                }
            }
        }
    }

    /// Lattice isotropy up to second order: Σw = 1, Σw c = 0, Σw c_a c_b = c_s² δ_ab.
    #[test]
    fn weights_have_the_lattice_moments() {
        check(&D3Q19);
        check(&D3Q27);
    }
}
