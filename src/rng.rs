//! Seed derivation. Every random choice in the harness draws from a generator seeded by
//! (experiment seed, stream, index), never from a global RNG, so that a unit of work gives the
//! same result whatever order or thread it runs in.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator used everywhere. ChaCha8 is specified independently of the `rand` version,
/// so seeds stay reproducible across dependency upgrades.
pub type Rng = ChaCha8Rng;

/// Named random streams, so that adding draws to one stage never shifts another stage's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u64)]
pub enum Stream {
    /// Which category/mesh each object slot gets.
    Mix = 1,
    /// Shape, size, mass, friction and texture of object `index`.
    Catalog = 2,
    /// Drop pose of object `index`.
    Drop = 3,
    /// Depth noise and dropouts of rendered view `index`.
    Sensor = 4,
    /// Camera-to-gripper calibration error of trial `index`.
    Calibration = 5,
    /// The pile seed of trial `index` of an experiment.
    Trial = 6,
    /// Where the operator puts back strays after attempt `index` of a trial.
    PutBack = 7,
    /// A policy's own random choices in attempt `index` (random-antipodal, dexnet4-style).
    Policy = 8,
    /// The seed of rebuild `index` (>= 1) of a pile whose physics blew up.
    Rebuild = 9,
    /// The scene seed of dataset image `index` (`pmsgp dataset`).
    DatasetScene = 10,
    /// Dataset image `index`'s setting, view pose and target.
    DatasetView = 11,
    /// Dataset image `index`'s candidate grasps.
    DatasetLabel = 12,
}

/// SplitMix64 finaliser: a bijective mix with good avalanche, used to combine seed parts.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives a 64-bit seed from the experiment seed, a stream and a unit index.
pub fn derive_seed(seed: u64, stream: Stream, index: u64) -> u64 {
    mix64(mix64(mix64(seed) ^ stream as u64) ^ index)
}

/// A generator for (seed, stream, index).
pub fn rng_for(seed: u64, stream: Stream, index: u64) -> Rng {
    Rng::seed_from_u64(derive_seed(seed, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn same_inputs_give_the_same_stream() {
        let a: Vec<u32> = (0..8)
            .map(|_| 0)
            .scan(rng_for(7, Stream::Drop, 3), |r, _: u32| Some(r.random()))
            .collect();
        let b: Vec<u32> = (0..8)
            .map(|_| 0)
            .scan(rng_for(7, Stream::Drop, 3), |r, _: u32| Some(r.random()))
            .collect();
        assert_eq!(a, b);
    }

    #[test]
    fn streams_and_indices_are_independent() {
        let s = derive_seed(7, Stream::Drop, 3);
        assert_ne!(s, derive_seed(7, Stream::Drop, 4));
        assert_ne!(s, derive_seed(7, Stream::Catalog, 3));
        assert_ne!(s, derive_seed(8, Stream::Drop, 3));
        // (seed, index) must not commute: unit 1 of seed 2 differs from unit 2 of seed 1.
        assert_ne!(derive_seed(1, Stream::Drop, 2), derive_seed(2, Stream::Drop, 1));
    }
}
