//! Counter-based random streams: every (seed, burst, particle) gets its own stream, so a
//! particle's draws do not depend on which thread computes it or in which order.

/// SplitMix64 finaliser: a bijective 64-bit mix with good avalanche.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// A SplitMix64 stream keyed by a seed and two counters.
pub(crate) struct Stream {
    state: u64,
}

impl Stream {
    /// The stream of item `index` in sub-stream `sub` of `seed`.
    pub fn new(seed: u64, sub: u64, index: u64) -> Self {
        let key = mix(seed ^ mix(sub.wrapping_add(GOLDEN)) ^ mix(index ^ 0x5851_f42d_4c95_7f2d));
        Stream { state: key }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        mix(self.state)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller; one of the pair is used, which keeps streams simple).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        let a: Vec<u64> = (0..4).map(|_| Stream::new(1, 0, 0).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(
            Stream::new(1, 0, 0).next_u64(),
            Stream::new(1, 0, 1).next_u64()
        );
        assert_ne!(
            Stream::new(1, 0, 0).next_u64(),
            Stream::new(1, 1, 0).next_u64()
        );
        assert_ne!(
            Stream::new(1, 0, 0).next_u64(),
            Stream::new(2, 0, 0).next_u64()
        );
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut s = Stream::new(7, 3, 11);
        let n = 200_000;
        let (mut su, mut sn, mut sn2) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            su += s.uniform();
            let g = s.normal();
            sn += g;
            sn2 += g * g;
        }
        let n = n as f64;
        assert!((su / n - 0.5).abs() < 0.005);
        assert!((sn / n).abs() < 0.01);
        assert!((sn2 / n - 1.0).abs() < 0.02);
    }
}
