//! The crate's random numbers: SplitMix64 (seed mixing, the tunnel's counter-keyed particle
//! streams, the search baselines) and xoshiro256++ seeded by it (training).
//!
//! Every generator here is a pure function of its seed, identical on every platform, so a
//! result never depends on the thread count or on which thread draws.

/// Increment of SplitMix64's Weyl sequence (2^64 / golden ratio).
const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function: a bijective 64-bit mix with good avalanche.
fn finalise(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One SplitMix64 step from state `z`: a well-mixed 64-bit value from any input (used to
/// derive seeds from seeds).
pub fn mix64(z: u64) -> u64 {
    finalise(z.wrapping_add(GOLDEN))
}

/// Uniform in `[0, 1)` from the top 53 of 64 random bits.
fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Standard normal from two uniforms in `[0, 1)` (Box–Muller; one value of the pair is used,
/// which keeps streams simple).
fn box_muller(u1: f64, u2: f64) -> f64 {
    let u1 = 1.0 - u1; // (0, 1]
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// SplitMix64 stream: fast, seedable, and identical on every platform.
#[derive(Debug, Clone)]
pub struct SplitMix {
    state: u64,
}

impl SplitMix {
    /// A stream started from `seed`.
    pub fn new(seed: u64) -> SplitMix {
        SplitMix { state: seed }
    }

    /// The stream of item `index` in sub-stream `sub` of `seed` (counter-based: the tunnel
    /// gives every (seed, burst, particle) its own stream, so a particle's draws do not
    /// depend on which thread computes it or in which order).
    pub fn keyed(seed: u64, sub: u64, index: u64) -> SplitMix {
        let key = finalise(
            seed ^ finalise(sub.wrapping_add(GOLDEN)) ^ finalise(index ^ 0x5851_F42D_4C95_7F2D),
        );
        SplitMix { state: key }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        finalise(self.state)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal sample (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.next_f64();
        box_muller(u1, self.next_f64())
    }
}

/// xoshiro256++ pseudo-random generator, seeded by SplitMix64. Training keeps one stream per
/// environment and one for minibatch shuffling, so results do not depend on how rayon
/// schedules work. The state is four `u64`s, which checkpoints store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    state: [u64; 4],
}

impl Rng {
    /// A generator seeded from `seed`.
    pub fn new(seed: u64) -> Self {
        let mut seeder = SplitMix::new(seed);
        let state = [
            seeder.next_u64(),
            seeder.next_u64(),
            seeder.next_u64(),
            seeder.next_u64(),
        ];
        Rng { state }
    }

    /// Independent stream number `stream` derived from `seed` (for per-environment RNGs).
    pub fn stream(seed: u64, stream: u64) -> Self {
        let a = mix64(seed ^ 0xA076_1D64_78BD_642F);
        Rng::new(mix64(stream.wrapping_mul(0xE703_7ED1_A0B4_28DB) ^ a))
    }

    /// The raw state (for checkpoints).
    pub fn state(&self) -> [u64; 4] {
        self.state
    }

    /// Rebuild from a raw state; an all-zero state (invalid for xoshiro) is an error.
    pub fn from_state(state: [u64; 4]) -> crate::Result<Self> {
        if state == [0; 4] {
            return Err(crate::Error::invalid("RNG state is all zeros"));
        }
        Ok(Rng { state })
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// Uniform in `[low, high)`.
    pub fn uniform_range(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform()
    }

    /// Standard normal sample (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        box_muller(u1, self.uniform())
    }

    /// Uniform integer in `[0, n)` (`n > 0`), without modulo bias worth mentioning (Lemire).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Fisher–Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference outputs of the generators as they were first written, so a refactor that
    /// changes one bit of any stream fails here (every result of the crate depends on them).
    #[test]
    fn streams_match_their_reference_values() {
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(SplitMix::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(SplitMix::keyed(1, 2, 3).next_u64(), KEYED_1_2_3);
        assert_eq!(Rng::new(7).next_u64(), XOSHIRO_7);
        assert_eq!(Rng::stream(7, 3).next_u64(), XOSHIRO_STREAM_7_3);
    }

    const KEYED_1_2_3: u64 = 0xA366_596E_0D87_2B24;
    const XOSHIRO_7: u64 = 0x0E2C_1A00_2AAE_913D;
    const XOSHIRO_STREAM_7_3: u64 = 0xC4BB_B682_8D18_8355;

    #[test]
    fn keyed_streams_differ_and_repeat() {
        let a: Vec<u64> = (0..4)
            .map(|_| SplitMix::keyed(1, 0, 0).next_u64())
            .collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let first = SplitMix::keyed(1, 0, 0).next_u64();
        assert_ne!(first, SplitMix::keyed(1, 0, 1).next_u64());
        assert_ne!(first, SplitMix::keyed(1, 1, 0).next_u64());
        assert_ne!(first, SplitMix::keyed(2, 0, 0).next_u64());
    }

    #[test]
    fn splitmix_uniform_and_normal_moments() {
        let mut s = SplitMix::keyed(7, 3, 11);
        let n = 200_000;
        let (mut su, mut sn, mut sn2) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            su += s.next_f64();
            let g = s.normal();
            sn += g;
            sn2 += g * g;
        }
        let n = n as f64;
        assert!((su / n - 0.5).abs() < 0.005);
        assert!((sn / n).abs() < 0.01);
        assert!((sn2 / n - 1.0).abs() < 0.02);
    }

    #[test]
    fn uniform_stays_in_range_and_repeats() {
        let mut a = SplitMix::new(7);
        let mut b = SplitMix::new(7);
        for _ in 0..1000 {
            let x = a.uniform(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&x));
            assert_eq!(x, b.uniform(-2.0, 3.0));
        }
    }

    #[test]
    fn xoshiro_streams_differ_and_repeat() {
        let mut a = Rng::stream(7, 0);
        let mut b = Rng::stream(7, 1);
        let mut c = Rng::stream(7, 0);
        let x = a.next_u64();
        assert_ne!(x, b.next_u64());
        assert_eq!(x, c.next_u64());
    }

    #[test]
    fn xoshiro_uniform_and_normal_moments() {
        let mut r = Rng::new(1);
        let n = 100_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            let z = r.normal();
            s += z;
            s2 += z * z;
        }
        assert!((s / n as f64).abs() < 0.02);
        assert!((s2 / n as f64 - 1.0).abs() < 0.02);
    }

    #[test]
    fn xoshiro_state_round_trip() {
        let mut r = Rng::new(3);
        r.next_u64();
        let mut q = Rng::from_state(r.state()).unwrap();
        assert_eq!(r.next_u64(), q.next_u64());
        assert!(Rng::from_state([0; 4]).is_err());
    }
}
