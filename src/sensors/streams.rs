//! Counter-based random streams: one independent ChaCha8 stream per
//! (master seed, run, axis, error term), docs/design.md §6.
//!
//! The key is built from (seed, run) and the ChaCha nonce (`set_stream`) from
//! (axis, term). A stream's output therefore depends on nothing else: not on the
//! thread that draws it, nor on which runs or axes were drawn before.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::axis::Axis;

/// The error terms that draw random numbers, each with its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Term {
    /// White noise (ARW / VRW).
    White = 0,
    /// First-order Gauss–Markov bias (its initial value and driving noise).
    GaussMarkov = 1,
    /// Turn-on bias drawn per run.
    TurnOnBias = 2,
    /// Rate random walk.
    RateRandomWalk = 3,
}

/// Streams per axis reserved for error terms; leaves room for new terms
/// without renumbering existing ones (which would change every result).
pub const TERMS_PER_AXIS: u64 = 16;

/// Domain tag mixed into the key so other modules seeding ChaCha from the same
/// (seed, run) with their own tag never share a stream with the sensor errors.
const DOMAIN: &[u8; 16] = b"insbench-sensors";

/// The 256-bit ChaCha key for (master seed, run).
pub fn key(seed: u64, run: u64) -> [u8; 32] {
    let mut k = [0u8; 32];
    k[..8].copy_from_slice(&seed.to_le_bytes());
    k[8..16].copy_from_slice(&run.to_le_bytes());
    k[16..].copy_from_slice(DOMAIN);
    k
}

/// The stream number of (axis, term): `axis * 16 + term`.
pub fn stream_id(axis: Axis, term: Term) -> u64 {
    axis.index() as u64 * TERMS_PER_AXIS + term as u64
}

/// The random stream of one (seed, run, axis, term), positioned at its start.
pub fn rng(seed: u64, run: u64, axis: Axis, term: Term) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::from_seed(key(seed, run));
    r.set_stream(stream_id(axis, term));
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn first(seed: u64, run: u64, axis: Axis, term: Term) -> [u64; 4] {
        let mut r = rng(seed, run, axis, term);
        std::array::from_fn(|_| r.next_u64())
    }

    #[test]
    fn streams_differ_by_every_coordinate() {
        let base = first(1, 2, Axis::GyroX, Term::White);
        assert_ne!(base, first(0, 2, Axis::GyroX, Term::White));
        assert_ne!(base, first(1, 3, Axis::GyroX, Term::White));
        assert_ne!(base, first(1, 2, Axis::GyroY, Term::White));
        assert_ne!(base, first(1, 2, Axis::GyroX, Term::GaussMarkov));
        // seed and run are not interchangeable
        assert_ne!(
            first(1, 2, Axis::AccZ, Term::White),
            first(2, 1, Axis::AccZ, Term::White)
        );
    }

    #[test]
    fn stream_is_reproducible() {
        assert_eq!(
            first(7, 9, Axis::AccY, Term::RateRandomWalk),
            first(7, 9, Axis::AccY, Term::RateRandomWalk)
        );
    }

    #[test]
    fn stream_ids_are_distinct() {
        let mut ids = std::collections::BTreeSet::new();
        for a in Axis::ALL {
            for t in [
                Term::White,
                Term::GaussMarkov,
                Term::TurnOnBias,
                Term::RateRandomWalk,
            ] {
                assert!(ids.insert(stream_id(a, t)));
            }
        }
    }
}
