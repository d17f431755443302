//! What the unit tests share (built for tests only): a seeded random number generator.

/// Numbers uniform in [0, 1) from Marsaglia's xorshift64 (shifts 13, 7, 17) started at `seed` (not 0):
/// the same sequence on every machine, so a test's random mesh or soup is the same on every run.
pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}
