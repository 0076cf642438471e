//! Counter-based sample streams: every value is a pure function of
//! (seed, pixel, sample index, dimension), so an image does not depend on the thread count
//! or tile order, and any single sample can be replayed on its own.
//!
//! Two kinds ([`SamplerKind`]):
//!
//! - `independent` (the default, as Mitsuba's): the stream of one pixel sample is keyed by a
//!   64-bit hash of (seed, pixel, sample); its d-th number is `mix(key + d·φ)` with
//!   SplitMix64's finaliser, whose outputs pass BigCrush as a counter-based generator.
//! - `sobol`: a padded, Owen-scrambled Sobol sequence (Burley, "Practical Hash-based Owen
//!   Scrambling", JCGT 2020, with Vegdahl's hash). Each draw (`next_1d`, or `next_2d`, which
//!   counts as two dimensions) is its own low-discrepancy set over the pixel's samples: the
//!   sample index is shuffled by a nested uniform scramble seeded by (seed, pixel, dimension),
//!   which maps every aligned block of 2^m indices onto another, and the point (Sobol's first
//!   dimension for a 1D draw, its first two for a 2D one) is Owen-scrambled with seeds of its
//!   own. The first 2^m samples of a pixel are then a (0, m, 2)-net in every 2D draw and
//!   stratified in every 1D draw at a given dimension (a draw only some samples make shifts
//!   their later dimensions: less stratification, never bias); different draws and pixels are
//!   decorrelated by their seeds. Each value is still uniform on [0, 1) on its own, so every
//!   estimator keeps its expectation; only the error changes.
//!
//! A branch made by splitting ([`Sampler::branch`]) starts again at dimension 0 under a key
//! derived from its parent's and the split's (depth, index). Under `sobol` the key is the
//! pixel's, not the sample's, and the branch keeps its sample's index: branch j of the split
//! at depth d is itself a scrambled Sobol stream over the pixel's samples, decorrelated from
//! its parent and siblings. Roulette and splitting decisions draw `next_1d` at the dimension
//! the path has reached, like any other decision.

use crate::math::Vec2;
use std::fmt;
use std::str::FromStr;

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const PHI: u64 = 0x9e37_79b9_7f4a_7c15;

/// How a render draws its numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SamplerKind {
    /// Independent uniform numbers (Mitsuba's `independent`).
    #[default]
    Independent,
    /// Padded Owen-scrambled Sobol (pbrt-v4's `PaddedSobolSampler`; Mitsuba's `ldsampler` is
    /// the same idea with Kollig–Keller scrambling: a (0, 2)-sequence per pair of dimensions).
    Sobol,
}

impl SamplerKind {
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Independent => "independent",
            SamplerKind::Sobol => "sobol",
        }
    }
}

impl fmt::Display for SamplerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SamplerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "independent" => Ok(SamplerKind::Independent),
            "sobol" => Ok(SamplerKind::Sobol),
            other => Err(format!("{other}: not a sampler; valid ones are independent, sobol")),
        }
    }
}

/// Columns of the generator matrix of Sobol's second dimension (Pascal's triangle mod 2:
/// v, v ^ (v >> 1), …), bit-reversed, combined per byte of the index: the dimension is linear
/// over GF(2), so `sobol1_reversed(i)` is the XOR of one entry per byte.
const SOBOL1_REVERSED: [[u32; 256]; 4] = {
    let mut cols = [0u32; 32];
    let mut v = 1u32 << 31;
    let mut j = 0;
    while j < 32 {
        cols[j] = v.reverse_bits();
        v ^= v >> 1;
        j += 1;
    }
    let mut t = [[0u32; 256]; 4];
    let mut byte = 0;
    while byte < 4 {
        let mut b = 0;
        while b < 256 {
            let mut r = 0u32;
            let mut k = 0;
            while k < 8 {
                if b >> k & 1 != 0 {
                    r ^= cols[8 * byte + k];
                }
                k += 1;
            }
            t[byte][b] = r;
            b += 1;
        }
        byte += 1;
    }
    t
};

/// Sobol's second dimension of `i`, bit-reversed.
#[inline]
fn sobol1_reversed(i: u32) -> u32 {
    let t = &SOBOL1_REVERSED;
    t[0][(i & 255) as usize] ^ t[1][(i >> 8 & 255) as usize] ^ t[2][(i >> 16 & 255) as usize] ^ t[3][(i >> 24) as usize]
}

/// Vegdahl's improvement of the Laine–Karras hash: a bijection of u32 in which each bit is
/// flipped by a hash of `seed` and the bits below it. On bit-reversed values, `rev(lk(rev(x)))`
/// flips each bit by the bits above it: a nested uniform (Owen) scramble of the fraction `x`.
#[inline]
fn lk(mut v: u32, seed: u32) -> u32 {
    v ^= v.wrapping_mul(0x3d20_adea);
    v = v.wrapping_add(seed);
    v = v.wrapping_mul((seed >> 16) | 1);
    v ^= v.wrapping_mul(0x0552_6c56);
    v ^= v.wrapping_mul(0x53a2_2864);
    v
}

/// The Owen scramble of the fraction `x` (its bits from the top).
#[cfg(test)]
fn owen(x: u32, seed: u32) -> u32 {
    lk(x.reverse_bits(), seed).reverse_bits()
}

#[inline]
fn unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The random stream of one camera sample.
#[derive(Clone, Debug)]
pub struct Sampler {
    key: u64,
    dim: u64,
    /// The sample index, bit-reversed (used by `sobol` only; its key leaves the index out).
    rindex: u32,
    kind: SamplerKind,
}

impl Sampler {
    /// Independent stream for sample `index` of pixel `pixel` under `seed`.
    pub fn new(seed: u64, pixel: u64, index: u64) -> Sampler {
        Sampler::of_kind(SamplerKind::Independent, seed, pixel, index)
    }

    /// Stream of `kind` for sample `index` of pixel `pixel` under `seed`.
    pub fn of_kind(kind: SamplerKind, seed: u64, pixel: u64, index: u64) -> Sampler {
        let pixel_key = mix64(mix64(seed ^ 0x5851_f42d_4c95_7f2d).wrapping_add(pixel));
        let key = match kind {
            SamplerKind::Independent => mix64(pixel_key.wrapping_add(index)),
            // Distinct from every independent key of the pixel, and the same for all its samples.
            SamplerKind::Sobol => mix64(pixel_key ^ 0xd1b5_4a32_d192_ed03),
        };
        Sampler { key, dim: 0, rindex: (index as u32).reverse_bits(), kind }
    }

    pub fn kind(&self) -> SamplerKind {
        self.kind
    }

    /// The stream of branch `index` created by splitting at vertex `depth` of the path that
    /// owns this stream. It depends only on this stream's key (and sample), `depth` and
    /// `index` (not on the dimension reached, nor on how many branches came before), and
    /// starts at dimension 0.
    pub fn branch(&self, depth: u32, index: u32) -> Sampler {
        let tag = ((depth as u64) << 32 | index as u64).wrapping_add(0x632b_e59b_d9b4_e019);
        Sampler { key: mix64(self.key ^ mix64(tag)), dim: 0, ..*self }
    }

    /// The Sobol draw at dimension `dim`: the sample's shuffled index and the seeds of the
    /// scrambles of its two coordinates. The shuffle is an Owen scramble of the index
    /// (`rev(lk(rev(index)))`), which maps each aligned block of 2^m indices onto another.
    #[inline]
    fn sobol_draw(&self, dim: u64) -> (u32, u32, u32) {
        let h = mix64(self.key.wrapping_add(dim.wrapping_mul(PHI)));
        let i = lk(self.rindex, h as u32).reverse_bits();
        (i, (h >> 32) as u32, (h.wrapping_mul(PHI) >> 32) as u32)
    }

    /// The 1D value at dimension `dim` of this stream, without advancing.
    #[inline]
    pub fn at(&self, dim: u64) -> f32 {
        match self.kind {
            SamplerKind::Independent => {
                let bits = mix64(self.key.wrapping_add(dim.wrapping_mul(PHI)));
                (bits >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
            }
            // Sobol's first dimension is the radical inverse rev(i), whose scramble
            // rev(lk(rev(rev(i)))) is rev(lk(i)).
            SamplerKind::Sobol => {
                let (i, s0, _) = self.sobol_draw(dim);
                unit(lk(i, s0).reverse_bits())
            }
        }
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

    /// Two numbers (dimensions d and d + 1); under `sobol` one 2D point of their own set.
    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        match self.kind {
            SamplerKind::Independent => {
                let x = self.next_1d();
                let y = self.next_1d();
                Vec2::new(x, y)
            }
            SamplerKind::Sobol => {
                let (i, s0, s1) = self.sobol_draw(self.dim);
                self.dim += 2;
                Vec2::new(unit(lk(i, s0).reverse_bits()), unit(lk(sobol1_reversed(i), s1).reverse_bits()))
            }
        }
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

    /// Sample `i` of pixel `p` at a draw after `skip` 1D draws (so odd dimensions are covered).
    fn sobol_2d(seed: u64, p: u64, i: u64, skip: usize) -> Vec2 {
        let mut s = Sampler::of_kind(SamplerKind::Sobol, seed, p, i);
        for _ in 0..skip {
            s.next_1d();
        }
        s.next_2d()
    }

    /// Every elementary interval of area 2^-m (2^a × 2^(m−a) cells, a = 0..=m) holds exactly
    /// one of the points: the definition of a (0, m, 2)-net in base 2.
    fn is_net(points: &[Vec2], m: u32) -> bool {
        (0..=m).all(|a| {
            let (nx, ny) = (1usize << a, 1usize << (m - a));
            let mut seen = vec![false; nx * ny];
            points.iter().all(|p| {
                let c = (p.y * ny as f32) as usize * nx + (p.x * nx as f32) as usize;
                !std::mem::replace(&mut seen[c], true)
            })
        })
    }

    #[test]
    fn sobol_pixel_samples_are_nets_in_every_draw() {
        // Deterministic properties, no tolerance: the first 2^m samples of a pixel form a
        // (0, m, 2)-net in each 2D draw and are stratified in each 1D draw, at even and odd
        // dimensions, for the main stream and a branch's, whatever the seed and pixel.
        for m in [1u32, 4, 6, 8] {
            for p in [0u64, 1, 77, 123_456] {
                for skip in [0usize, 1, 2, 7] {
                    let pts: Vec<Vec2> = (0..1u64 << m).map(|i| sobol_2d(5, p, i, skip)).collect();
                    assert!(is_net(&pts, m), "m={m} pixel={p} skip={skip}");
                    let pts: Vec<Vec2> = (0..1u64 << m)
                        .map(|i| Sampler::of_kind(SamplerKind::Sobol, 5, p, i).branch(3, 2).next_2d())
                        .collect();
                    assert!(is_net(&pts, m), "branch: m={m} pixel={p}");
                    let mut bins = vec![0u32; 1 << m];
                    for i in 0..1u64 << m {
                        let v = Sampler::of_kind(SamplerKind::Sobol, 9, p, i).at(skip as u64);
                        assert!((0.0..1.0).contains(&v));
                        bins[(v * (1u32 << m) as f32) as usize] += 1;
                    }
                    assert!(bins.iter().all(|&b| b == 1), "1D m={m} pixel={p} dim={skip}");
                }
            }
        }
    }

    /// χ² statistic and p-value of `n` points against the uniform density on a k×k grid.
    fn chi2_uniform(points: impl Iterator<Item = Vec2>, k: usize, n: usize) -> f64 {
        let mut bins = vec![0f64; k * k];
        for p in points {
            bins[(p.y * k as f32) as usize * k + (p.x * k as f32) as usize] += 1.0;
        }
        let e = n as f64 / (k * k) as f64;
        let stat: f64 = bins.iter().map(|o| (o - e).powi(2) / e).sum();
        crate::chi2::gamma_q((k * k - 1) as f64 / 2.0, stat / 2.0)
    }

    #[test]
    fn sobol_values_are_uniform_and_decorrelated_across_pixels_and_draws() {
        // Across pixels (one sample each) a draw must be uniform, and two draws of the same
        // path independent: χ² on a 16×16 grid over 64k points (expected count 256 per cell).
        // A correct sampler fails each test with probability 1e-4; the seeds are fixed.
        let n = 65_536;
        let k = 16;
        fn mk(p: usize) -> Sampler {
            Sampler::of_kind(SamplerKind::Sobol, 3, p as u64, 5)
        }
        type Draw = Box<dyn Fn(usize) -> Vec2>;
        let cases: [(&str, Draw); 4] = [
            ("2D draw", Box::new(|p| mk(p).next_2d())),
            ("dims 0 and 2", Box::new(|p| Vec2::new(mk(p).at(0), mk(p).at(2)))),
            ("dims 1 and 7", Box::new(|p| Vec2::new(mk(p).at(1), mk(p).at(7)))),
            ("parent and branch", Box::new(|p| Vec2::new(mk(p).at(0), mk(p).branch(1, 1).at(0)))),
        ];
        for (name, f) in cases {
            let pv = chi2_uniform((0..n).map(&f), k, n);
            assert!(pv > 1e-4, "{name}: p = {pv}");
        }
        // Within one pixel, samples 0..4096 of two different draws must not be correlated
        // either (each is a net, jointly they must look independent).
        let pv = chi2_uniform((0..4096u64).map(|i| Vec2::new(sobol_2d(1, 9, i, 0).x, sobol_2d(1, 9, i, 2).x)), 8, 4096);
        assert!(pv > 1e-4, "two draws of one pixel: p = {pv}");
    }

    #[test]
    fn sobol_estimates_are_unbiased_and_better_than_independent() {
        // ∫∫ f over the unit square for a smooth f, estimated per pixel with 64 samples and
        // averaged over 4096 pixels: both kinds must agree with the exact value within 5
        // standard errors of their own spread; the scrambled net's per-pixel error must be far
        // below the independent one's (for smooth 2D integrands RQMC error falls like
        // N^-1.5 and more; at 64 samples a factor > 4 in RMS is a loose bound).
        let f = |u: Vec2| (u.x * u.y * 3.0).exp();
        let exact = {
            // ∫0^1 (e^{3y} − 1)/(3y) dy, by a fine midpoint rule.
            let m = 200_000;
            (0..m).map(|j| (j as f64 + 0.5) / m as f64).map(|y| ((3.0 * y).exp() - 1.0) / (3.0 * y)).sum::<f64>()
                / m as f64
        };
        let mut rms = [0f64; 2];
        for (ki, kind) in [SamplerKind::Independent, SamplerKind::Sobol].into_iter().enumerate() {
            let (pixels, spp) = (4096u64, 64u64);
            let est: Vec<f64> = (0..pixels)
                .map(|p| {
                    (0..spp).map(|i| f(Sampler::of_kind(kind, 2, p, i).next_2d()) as f64).sum::<f64>() / spp as f64
                })
                .collect();
            let mean = est.iter().sum::<f64>() / pixels as f64;
            let var = est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (pixels - 1) as f64;
            let se = (var / pixels as f64).sqrt();
            assert!((mean - exact).abs() < 5.0 * se, "{kind}: mean {mean} vs {exact} (SE {se})");
            rms[ki] = var.sqrt();
        }
        assert!(rms[1] * 4.0 < rms[0], "sobol RMS {} vs independent {}", rms[1], rms[0]);
    }

    #[test]
    fn sobol_tables_match_the_generator_matrices() {
        // Sobol's second dimension by its definition (one column per index bit), against the
        // byte tables; and the Owen scramble keeps the first 2^m points of the radical inverse
        // a permutation of the 2^m cells (it only permutes within the dyadic tree).
        let direct = |mut i: u32| {
            let (mut r, mut v) = (0u32, 1u32 << 31);
            while i != 0 {
                if i & 1 != 0 {
                    r ^= v;
                }
                i >>= 1;
                v ^= v >> 1;
            }
            r
        };
        let mut x = 0x1234_5678u32;
        for i in (0..4096).chain((0..4096).map(|_| {
            x = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
            x
        })) {
            assert_eq!(sobol1_reversed(i).reverse_bits(), direct(i), "i = {i:#x}");
        }
        assert_eq!((0..8).map(direct).map(|v| v >> 29).collect::<Vec<_>>(), [0, 4, 6, 2, 5, 1, 3, 7]);
        let mut cells: Vec<u32> = (0..256u32).map(|i| owen(i.reverse_bits(), 0xdead_beef) >> 24).collect();
        cells.sort();
        assert_eq!(cells, (0..256).collect::<Vec<_>>());
    }

    #[test]
    fn kinds_parse_and_differ() {
        assert_eq!("sobol".parse::<SamplerKind>(), Ok(SamplerKind::Sobol));
        assert_eq!(" independent".parse::<SamplerKind>(), Ok(SamplerKind::Independent));
        assert!("halton".parse::<SamplerKind>().unwrap_err().contains("independent, sobol"));
        assert_eq!(SamplerKind::default(), SamplerKind::Independent);
        // The independent stream is unchanged by the kinds (images of old seeds stay).
        let a = Sampler::new(7, 12, 3);
        let b = Sampler::of_kind(SamplerKind::Independent, 7, 12, 3);
        assert_eq!(a.at(4).to_bits(), b.at(4).to_bits());
        assert_ne!(a.at(0), Sampler::of_kind(SamplerKind::Sobol, 7, 12, 3).at(0));
        let mut s = Sampler::of_kind(SamplerKind::Sobol, 7, 12, 3);
        s.next_2d();
        assert_eq!(s.dimension(), 2, "a 2D draw counts two dimensions");
    }
}
