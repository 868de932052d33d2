//! Seeded random streams, shared by the world (radio losses) and the agents (epsilon choices):
//! the world derives each robot's seed and hands it over in `Setup`, so both sides must agree
//! on this code. Every source of randomness of a run is its own ChaCha8 stream whose seed is
//! derived from the run seed, a stream tag and an index, so adding draws to one stream never
//! shifts another. Uniform draws are written here (not taken from `rand`) so results do not
//! depend on a distribution implementation.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

/// The radio's loss decisions.
pub const STREAM_RADIO: u64 = 1;
/// One robot's own choices (epsilon-greedy), indexed by robot.
pub const STREAM_ROBOT: u64 = 2;

/// The seed of stream `tag`/`index` of a run with seed `seed` (splitmix64 mixing).
pub fn stream_seed(seed: u64, tag: u64, index: u64) -> u64 {
    let mut x = seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    for _ in 0..2 {
        x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x = z ^ (z >> 31);
    }
    x
}

/// A seeded random stream.
#[derive(Clone)]
pub struct Stream {
    rng: ChaCha8Rng,
}

impl Stream {
    pub fn new(seed: u64) -> Stream {
        Stream { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// Uniform in [0, 1), from 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `0..n` (n > 0), by rejection so it is exactly uniform.
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0);
        let zone = u64::MAX - (u64::MAX % n);
        loop {
            let x = self.rng.next_u64();
            if x < zone {
                return x % n;
            }
        }
    }
}
