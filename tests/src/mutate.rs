//! Seeded input mutation for robustness tests of parsers and loaders: random bytes, and
//! truncations, bit flips, byte insertions and deletions and block duplications of a valid
//! input. Bounded and reproducible (a fixed seed per test), so CI stays fast and a failure
//! replays; the cargo-fuzz targets explore further.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` inputs derived from `valid` (and a share of unrelated random bytes), seeded.
pub fn inputs(valid: &[u8], n: usize, seed: u64) -> Vec<Vec<u8>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let mut v = valid.to_vec();
            match rng.random_range(0..6) {
                0 => {
                    let len = rng.random_range(0..(valid.len() + 64));
                    v = (0..len).map(|_| rng.random()).collect();
                }
                1 => v.truncate(rng.random_range(0..=valid.len())),
                _ => {
                    for _ in 0..rng.random_range(1..8) {
                        if v.is_empty() {
                            v.push(rng.random());
                            continue;
                        }
                        let i = rng.random_range(0..v.len());
                        match rng.random_range(0..4) {
                            0 => v[i] ^= 1 << rng.random_range(0..8),
                            1 => v.insert(i, rng.random()),
                            2 => {
                                v.remove(i);
                            }
                            _ => {
                                let end = (i + rng.random_range(1..32)).min(v.len());
                                let block = v[i..end].to_vec();
                                let at = rng.random_range(0..=v.len());
                                v.splice(at..at, block);
                            }
                        }
                    }
                }
            }
            v
        })
        .collect()
}
