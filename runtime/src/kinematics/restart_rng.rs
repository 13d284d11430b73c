//! The deterministic SplitMix64 generator that places the random restarts
//! of [`super::Chain::inverse`]. Kept (rather than `rand_chacha`) because the
//! restart points are part of the IK's behaviour: with `ChaCha8Rng` one of
//! the 180 poses of `ik_converges_on_random_reachable_poses` (chiba with a
//! posture) no longer converges within its restarts, and the synthetic
//! capture sets (`synth`, which uses IK) would change.

/// A tiny deterministic generator for IK restarts.
pub(super) struct SplitMix64(pub(super) u64);

impl SplitMix64 {
    /// The next value, uniform in `[0, 1)` (53 bits).
    pub(super) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}
