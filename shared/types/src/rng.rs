//! SplitMix64 (Steele, Lea, Flood 2014), written out here rather than taken from `rand`: a road,
//! a dropped sample or a run id that a seed or key gives must stay the same across dependency
//! upgrades, and it is ten lines with a fixed definition. Every use in emsus goes through here.

/// The golden-ratio increment of SplitMix64.
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The finaliser's two rounds: z = (z ^ (z >> shift)) * multiplier (wrapping).
pub const MIX_ROUNDS: [(u32, u64); 2] = [(30, 0xBF58_476D_1CE4_E5B9), (27, 0x94D0_49BB_1331_11EB)];

/// The finaliser's last shift: z ^ (z >> 31).
pub const MIX_LAST_SHIFT: u32 = 31;

/// SplitMix64's finaliser: a bijective mix of 64 bits (nearby inputs give unrelated outputs).
pub fn mix(mut z: u64) -> u64 {
    for (shift, multiplier) in MIX_ROUNDS {
        z = (z ^ (z >> shift)).wrapping_mul(multiplier);
    }
    z ^ (z >> MIX_LAST_SHIFT)
}

/// The SplitMix64 generator.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose first output is the mix of `state` plus one increment.
    pub fn at(state: u64) -> Self {
        Self { state }
    }

    /// A generator for one independent stream of a run's seed (left phases, right phases, ...).
    pub fn stream(seed: u64, stream: u64) -> Self {
        let mut g = Self::at(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
        g.next_u64(); // decorrelate nearby seeds
        g
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix(self.state)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_uniform() {
        let mut a = SplitMix64::stream(42, 1);
        let mut b = SplitMix64::stream(42, 1);
        let xs: Vec<f64> = (0..10_000).map(|_| a.next_f64()).collect();
        assert!(
            xs.iter()
                .all(|&x| x == b.next_f64() && (0.0..1.0).contains(&x))
        );
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        assert_ne!(
            SplitMix64::stream(42, 2).next_u64(),
            SplitMix64::stream(42, 1).next_u64()
        );
    }
}
