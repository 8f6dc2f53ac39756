//! Deterministic random streams: every tap draws from its own ChaCha8 stream derived from
//! (seed, split, purpose, index), so output is independent of thread count and of generation order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The RNG for item `index` of stream `purpose` in split `split` of run `seed`.
pub fn stream(seed: u64, split: u64, purpose: u64, index: u64) -> ChaCha8Rng {
    let mut h = splitmix64(seed);
    h = splitmix64(h ^ split.wrapping_mul(0xA076_1D64_78BD_642F));
    h = splitmix64(h ^ purpose.wrapping_mul(0xE703_7ED1_A0B4_28DB));
    h = splitmix64(h ^ index);
    ChaCha8Rng::seed_from_u64(h)
}

/// One standard-normal draw.
pub fn normal<R: rand::Rng + ?Sized>(rng: &mut R) -> f64 {
    StandardNormal.sample(rng)
}
