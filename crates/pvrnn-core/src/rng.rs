//! Seeded, reproducible randomness: one seed reproduces a run bit for bit on one machine.

use crate::Real;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// The project's generator: ChaCha8, portable and stable across platforms and versions.
pub type SeededRng = rand_chacha::ChaCha8Rng;

/// A generator from a seed.
pub fn rng_from_seed(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

/// A generator for an independent sub-stream `stream` of `seed` (e.g. one per sequence or trial).
pub fn substream(seed: u64, stream: u64) -> SeededRng {
    let mut r = SeededRng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Fills `out` with standard normal draws.
pub fn fill_normal<T: Real>(rng: &mut SeededRng, out: &mut [T]) {
    for o in out {
        let x: f64 = StandardNormal.sample(rng);
        *o = T::of(x);
    }
}

/// Fills `out` with uniform draws on `[-b, b)`.
pub fn fill_uniform<T: Real>(rng: &mut SeededRng, b: f64, out: &mut [T]) {
    for o in out {
        let u: f64 = rng.random::<f64>();
        *o = T::of((2.0 * u - 1.0) * b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_different_seed_different() {
        let mut a = vec![0.0f32; 16];
        let mut b = vec![0.0f32; 16];
        fill_normal(&mut rng_from_seed(7), &mut a);
        fill_normal(&mut rng_from_seed(7), &mut b);
        assert_eq!(a, b);
        fill_normal(&mut rng_from_seed(8), &mut b);
        assert_ne!(a, b);
        fill_normal(&mut substream(7, 1), &mut b);
        assert_ne!(a, b);
        let mut u = vec![0.0f64; 1000];
        fill_uniform(&mut rng_from_seed(1), 0.5, &mut u);
        assert!(u.iter().all(|x| (-0.5..0.5).contains(x)));
        let mean = u.iter().sum::<f64>() / 1000.0;
        assert!(mean.abs() < 0.05);
    }
}
