//! Counter-based random numbers: every value is a pure function of
//! (seed, pixel, sample index, dimension), so an image does not depend on the thread count
//! or tile order, and any single sample can be replayed on its own.
//!
//! The stream for one pixel sample is keyed by a 64-bit hash of (seed, pixel, sample);
//! the d-th number is `mix(key + d·φ)` with SplitMix64's finaliser, whose outputs pass
//! BigCrush as a counter-based generator.

use crate::math::Vec2;

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const PHI: u64 = 0x9e37_79b9_7f4a_7c15;

/// The random stream of one camera sample.
#[derive(Clone, Debug)]
pub struct Sampler {
    key: u64,
    dim: u64,
}

impl Sampler {
    /// Stream for sample `index` of pixel `pixel` under `seed`.
    pub fn new(seed: u64, pixel: u64, index: u64) -> Sampler {
        let key = mix64(mix64(mix64(seed ^ 0x5851_f42d_4c95_7f2d).wrapping_add(pixel)).wrapping_add(index));
        Sampler { key, dim: 0 }
    }

    /// The stream of branch `index` created by splitting at vertex `depth` of the path that
    /// owns this stream. It depends only on this stream's key, `depth` and `index` (not on the
    /// dimension reached, nor on how many branches came before), and starts at dimension 0.
    pub fn branch(&self, depth: u32, index: u32) -> Sampler {
        let tag = ((depth as u64) << 32 | index as u64).wrapping_add(0x632b_e59b_d9b4_e019);
        Sampler { key: mix64(self.key ^ mix64(tag)), dim: 0 }
    }

    /// The value at dimension `dim` of this stream, without advancing.
    #[inline]
    pub fn at(&self, dim: u64) -> f32 {
        let bits = mix64(self.key.wrapping_add(dim.wrapping_mul(PHI)));
        (bits >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// The current dimension (how many numbers have been drawn).
    pub fn dimension(&self) -> u64 {
        self.dim
    }

    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let v = self.at(self.dim);
        self.dim += 1;
        v
    }

    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        let x = self.next_1d();
        let y = self.next_1d();
        Vec2::new(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pure_function_of_inputs() {
        let mut a = Sampler::new(7, 12, 3);
        let mut b = Sampler::new(7, 12, 3);
        for _ in 0..100 {
            assert_eq!(a.next_1d().to_bits(), b.next_1d().to_bits());
        }
        let c = Sampler::new(7, 12, 4);
        assert_ne!(Sampler::new(7, 12, 3).at(0), c.at(0));
        assert_eq!(Sampler::new(7, 12, 3).at(5), {
            let mut s = Sampler::new(7, 12, 3);
            for _ in 0..5 {
                s.next_1d();
            }
            s.next_1d()
        });
    }

    #[test]
    fn branch_streams_are_distinct_and_independent_of_position() {
        let mut a = Sampler::new(7, 12, 3);
        let b0 = a.branch(2, 1);
        a.next_1d();
        let b1 = a.branch(2, 1);
        assert_eq!(b0.at(0).to_bits(), b1.at(0).to_bits());
        assert_eq!(b0.dimension(), 0);
        assert_ne!(a.branch(2, 1).at(0), a.branch(2, 2).at(0));
        assert_ne!(a.branch(2, 1).at(0), a.branch(3, 1).at(0));
        assert_ne!(a.branch(2, 1).at(0), Sampler::new(7, 12, 4).branch(2, 1).at(0));
    }

    #[test]
    fn uniform_mean_and_range() {
        // Mean of N uniforms is 1/2 with standard error sqrt(1/12/N); allow 5 SE.
        let n = 200_000;
        let mut sum = 0.0f64;
        for i in 0..n {
            let v = Sampler::new(1, i, 0).at(0);
            assert!((0.0..1.0).contains(&v));
            sum += v as f64;
        }
        let se = (1.0 / 12.0 / n as f64).sqrt();
        assert!((sum / n as f64 - 0.5).abs() < 5.0 * se);
    }
}
