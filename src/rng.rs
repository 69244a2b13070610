//! A small seeded generator (SplitMix64, Steele et al. 2014) with uniform and normal draws:
//! the same seed gives the same stream on every machine, with no dependency.

/// SplitMix64.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The seed of a test's fresh random inputs: `MAGSWARM_TEST_SEED` when set, else the
    /// clock. The test prints it (as `test: MAGSWARM_TEST_SEED=...`) so that a failure can be
    /// rerun exactly; the library itself prints nothing.
    pub fn fresh_seed() -> u64 {
        std::env::var("MAGSWARM_TEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(1)
            })
    }

    /// A unit test's generator from [`Self::fresh_seed`], its seed printed to the test's
    /// captured output (shown when it fails).
    #[cfg(test)]
    pub(crate) fn fresh(test: &str) -> Self {
        let seed = Self::fresh_seed();
        println!("{test}: MAGSWARM_TEST_SEED={seed}");
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(1e-300);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * self.unit()).cos()
    }
}
