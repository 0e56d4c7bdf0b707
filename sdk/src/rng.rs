//! Counter-based random numbers: ChaCha8 keyed by (seed, step), stream = particle id, word
//! position = stream index. A number depends only on its key, never on call order, so runs are
//! identical whatever the thread count, chunking or restart point.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A uniform number in [0, 1) from the top 53 bits of a u64.
#[inline]
fn unit(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Standard normal for key (seed, step, id, stream), by Box–Muller.
pub fn normal(seed: u64, step: u64, id: u64, stream: u64) -> f64 {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&step.to_le_bytes());
    let mut r = ChaCha8Rng::from_seed(key);
    r.set_stream(id);
    // Each stream index consumes 4 u32 words (two u64).
    r.set_word_pos(stream as u128 * 4);
    let u1 = unit(r.next_u64());
    let u2 = unit(r.next_u64());
    (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_normal_moments_and_key_dependence() {
        let n = 200_000u64;
        let (mut s1, mut s2) = (0.0, 0.0);
        for id in 0..n {
            let x = normal(7, 3, id, 1);
            s1 += x;
            s2 += x * x;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // Standard error of the mean is 1/sqrt(n) = 0.0022; of the variance sqrt(2/n) = 0.0032.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert_eq!(normal(1, 2, 3, 4), normal(1, 2, 3, 4));
        assert_ne!(normal(1, 2, 3, 4), normal(2, 2, 3, 4));
        assert_ne!(normal(1, 2, 3, 4), normal(1, 3, 3, 4));
        assert_ne!(normal(1, 2, 3, 4), normal(1, 2, 3, 5));
    }
}
