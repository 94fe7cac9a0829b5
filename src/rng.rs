//! Random streams (SPEC §6): one `Xoshiro256PlusPlus` stream per session, seeded from
//! (the configuration's stream key, which includes the sweep seed, and the session's index),
//! and the two ways a 64-bit draw is used.
//!
//! A draw's high 32 bits decide a probability ([`chance`]) and its low 32 bits pick an index
//! ([`below`]), so one draw can decide "explore?" and "which action?" at once. Both engines
//! make exactly the same draws in the same order (see [`crate::engine`]); a lane that needs no
//! draw makes none. The teacher and learner variants draw from a second stream per session
//! ([`Stream::variants`]), so that at their defaults the first is drawn as before.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// One session's random stream.
#[derive(Clone, Debug)]
pub struct Stream(Xoshiro256PlusPlus);

impl Stream {
    /// The stream of session `index` of the configuration whose stream key is `key`.
    pub fn for_session(key: u64, index: u32) -> Stream {
        Stream(Xoshiro256PlusPlus::seed_from_u64(mix(
            key ^ mix(u64::from(index))
        )))
    }

    /// The session's second stream, for the draws of the variants of SPEC §9: this stream
    /// advanced by 2^128 draws (Xoshiro's jump), so it never overlaps the first, and the first
    /// draws exactly as it did before the variants existed.
    pub fn variants(&self) -> Stream {
        let mut jumped = self.0.clone();
        jumped.jump();
        Stream(jumped)
    }

    #[inline(always)]
    pub fn draw(&mut self) -> u64 {
        self.0.next_u64()
    }
}

/// SplitMix64's finaliser: decorrelates nearby keys and indices.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// `true` with probability `p`, from the draw's high 32 bits.
#[inline(always)]
pub fn chance(draw: u64, p: f64) -> bool {
    ((draw >> 32) as f64) * (1.0 / 4_294_967_296.0) < p
}

/// A uniform index in `0..n`, from the draw's low 32 bits (Lemire's multiply-shift: no
/// division; the bias is below `n / 2^32`).
#[inline(always)]
pub fn below(draw: u64, n: u32) -> u32 {
    (((draw & 0xffff_ffff) * u64::from(n)) >> 32) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_key_and_index_and_repeat_exactly() {
        let first = |key, index| Stream::for_session(key, index).draw();
        assert_eq!(first(1, 2), first(1, 2));
        assert_ne!(first(1, 2), first(1, 3));
        assert_ne!(first(1, 2), first(2, 2));
    }

    #[test]
    fn chance_and_below_cover_their_ranges() {
        assert!(!chance(0, 0.0));
        assert!(chance(0, 1e-12));
        assert!(chance(u64::MAX, 1.0));
        assert!(!chance(u64::MAX, 0.999_999));
        assert_eq!(below(0, 7), 0);
        assert_eq!(below(u64::MAX, 7), 6);
        assert_eq!(below(0xffff_ffff_0000_0000, 7), 0);
    }

    #[test]
    fn below_is_uniform() {
        // 80 000 draws over 8 bins: each count is Binomial(80 000, 1/8), sd ≈ 93.5; a band of
        // ±5 sd fails by chance with probability below 1e-5 per bin.
        let mut stream = Stream::for_session(42, 0);
        let mut counts = [0u32; 8];
        for _ in 0..80_000 {
            counts[below(stream.draw(), 8) as usize] += 1;
        }
        for count in counts {
            assert!((count as f64 - 10_000.0).abs() < 5.0 * 93.5, "{counts:?}");
        }
    }
}
