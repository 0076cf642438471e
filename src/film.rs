//! Reconstruction filters and the film: per-pixel mean and variance of the samples.
//!
//! Filters are applied by filter importance sampling (pbrt-v4 §8.8): each sample's position
//! is drawn from the separable filter about its pixel centre and carries weight
//! f(x)/(p(x)·∫f), so every sample belongs to exactly one pixel (no locks, no splatting),
//! and the expected pixel value is the filter-weighted average of radiance, as in Mitsuba.
//! Near the image's edges the filter is restricted to the image (positions outside are drawn
//! again), as Mitsuba's film only sees samples taken inside the image (its `sample_border`
//! is off by default): an edge pixel is the average over the part of its filter that lies in
//! the image.

use crate::math::{Color, Distribution1D, Vec2};

#[derive(Clone, Debug)]
pub enum Filter {
    /// Radius 0.5: the pixel's own square.
    Box,
    Tent {
        radius: f32,
    },
    /// Mitsuba's gaussian: exp(−x²/2σ²) − exp(−r²/2σ²) on [−r, r] with r = 4σ.
    Gaussian {
        stddev: f32,
        table: Box<FilterTable>,
    },
}

/// A tabulated 1D filter for sampling: piecewise-constant pdf over `bins` cells.
#[derive(Clone, Debug)]
pub struct FilterTable {
    radius: f32,
    shape: GaussianShape,
    distr: Distribution1D,
    integral: f32,
}

impl Filter {
    pub fn gaussian(stddev: f32) -> Filter {
        let radius = 4.0 * stddev;
        let shape = GaussianShape::new(stddev, radius);
        let f = |x: f32| shape.eval(x);
        let bins = 1024;
        let w: Vec<f32> = (0..bins)
            .map(|i| {
                // Average of f over the cell (16-point midpoint rule).
                let a = -radius + 2.0 * radius * i as f32 / bins as f32;
                let h = 2.0 * radius / bins as f32;
                (0..16).map(|k| f(a + h * (k as f32 + 0.5) / 16.0)).sum::<f32>() / 16.0
            })
            .collect();
        let integral = w.iter().sum::<f32>() * 2.0 * radius / bins as f32;
        let distr = Distribution1D::new(&w).expect("gaussian filter has positive weight");
        Filter::Gaussian { stddev, table: Box::new(FilterTable { radius, shape, distr, integral }) }
    }

    pub fn radius(&self) -> f32 {
        match self {
            Filter::Box => 0.5,
            Filter::Tent { radius } => *radius,
            Filter::Gaussian { stddev, .. } => 4.0 * stddev,
        }
    }

    /// Offset from the pixel centre and the sample weight, restricted to offsets in
    /// [lo, hi] (the image, relative to the pixel centre): positions outside are drawn again
    /// with `more()`. The conditional density is the filter's restricted and renormalised, so
    /// E[w·L] is the average of L over the filter's part inside the image, weighted by the
    /// filter (for the tabulated Gaussian, whose pdf is the filter's up to its 1024-bin
    /// quadrature, to about 1e-4; tested).
    #[inline]
    pub fn sample_within(&self, u: Vec2, lo: Vec2, hi: Vec2, mut more: impl FnMut() -> Vec2) -> (Vec2, f32) {
        let (mut o, mut w) = self.sample(u);
        // Bounded: a pixel centre lies inside the image, so at least a quarter of any
        // symmetric filter's mass is inside; 64 misses in a row have probability < 1e-8.
        for _ in 0..64 {
            if o.x >= lo.x && o.x <= hi.x && o.y >= lo.y && o.y <= hi.y {
                break;
            }
            (o, w) = self.sample(more());
        }
        (o.clamp(lo, hi), w)
    }

    /// Offset from the pixel centre and the sample weight.
    #[inline]
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        match self {
            Filter::Box => (u - Vec2::splat(0.5), 1.0),
            Filter::Tent { radius } => (Vec2::new(sample_tent(u.x, *radius), sample_tent(u.y, *radius)), 1.0),
            Filter::Gaussian { table, .. } => {
                let (x, wx) = table.sample(u.x);
                let (y, wy) = table.sample(u.y);
                (Vec2::new(x, y), wx * wy)
            }
        }
    }
}

#[cfg(test)]
fn gaussian_eval(x: f32, stddev: f32, radius: f32) -> f32 {
    GaussianShape::new(stddev, radius).eval(x)
}

/// exp(a·x²) − exp(a·r²), a = −1/2σ², with its constant term computed once (not per sample).
#[derive(Clone, Copy, Debug)]
struct GaussianShape {
    a: f32,
    floor: f32,
}

impl GaussianShape {
    fn new(stddev: f32, radius: f32) -> GaussianShape {
        let a = -1.0 / (2.0 * stddev * stddev);
        GaussianShape { a, floor: (a * radius * radius).exp() }
    }

    #[inline]
    fn eval(self, x: f32) -> f32 {
        ((self.a * x * x).exp() - self.floor).max(0.0)
    }
}

impl FilterTable {
    fn sample(&self, u: f32) -> (f32, f32) {
        let (i, ur) = self.distr.sample(u);
        let n = self.distr.len() as f32;
        let h = 2.0 * self.radius / n;
        let x = -self.radius + h * (i as f32 + ur);
        let pdf = self.distr.pmf(i) / h;
        let w = self.shape.eval(x) / (pdf * self.integral);
        (x, w)
    }
}

fn sample_tent(u: f32, r: f32) -> f32 {
    if u < 0.5 {
        -r + r * (2.0 * u).sqrt()
    } else {
        r - r * (2.0 - 2.0 * u).sqrt()
    }
}

/// Fixed-point scales of the film's sums: a pixel's sum of values is an integer count of
/// 2^−SUM_SHIFT, its sum of squares one of 2^−SQ_SHIFT. Integer addition is associative, so a
/// pixel's sums do not depend on the order or grouping its samples were added in (passes,
/// tiles, threads, shards of the sample range merged later, a render resumed from a
/// checkpoint): each of those gives the bit-identical image. Values keep full f32 precision
/// from 2^−40 up in the sums, and squares from 2^−24 up (values from 2^−12) in the squares;
/// the sums hold up to 2^63 and 2^79.
pub const SUM_SHIFT: i32 = 64;
pub const SQ_SHIFT: i32 = 48;

/// `v`·2^shift as an integer (toward zero; subnormals are 0; beyond ±2^126 it saturates).
#[inline]
pub fn to_fixed(v: f64, shift: i32) -> i128 {
    // Fast path (most samples): v·2^(shift − 32) splits into an integer part below 2^52 and a
    // fraction, each converted exactly by one float-to-i64 instruction.
    let a = v * pow2(shift - 32);
    if a.abs() < (1u64 << 52) as f64 {
        // Truncation by the conversion itself (exact below 2^52): no call to libm's trunc
        // where the target has no SSE4.1.
        let hi = a as i64;
        let lo = ((a - hi as f64) * 4294967296.0) as i64;
        return ((hi as i128) << 32) + lo as i128;
    }
    to_fixed_wide(v, shift)
}

/// 2^e for |e| < 1000, exactly (a power of two's bits).
#[inline(always)]
const fn pow2(e: i32) -> f64 {
    f64::from_bits(((1023 + e) as u64) << 52)
}

#[inline(never)]
fn to_fixed_wide(v: f64, shift: i32) -> i128 {
    let bits = v.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32;
    if exp == 0 {
        return 0;
    }
    let mant = ((bits & ((1u64 << 52) - 1)) | (1u64 << 52)) as i128;
    // v = mant · 2^(exp − 1075)
    let e = exp - 1075 + shift;
    let r = if e >= 0 {
        if e > 126 - 53 {
            1i128 << 126
        } else {
            mant << e
        }
    } else if e > -64 {
        mant >> -e
    } else {
        0
    };
    if bits >> 63 != 0 {
        -r
    } else {
        r
    }
}

#[inline]
fn from_fixed(x: i128, shift: i32) -> f64 {
    x as f64 * pow2(-shift)
}

/// One pixel's exact sums: Σ value and Σ value² per channel (fixed point, see [`SUM_SHIFT`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelSums {
    pub sum: [i128; 3],
    pub sum_sq: [i128; 3],
}

impl PixelSums {
    #[inline]
    fn add_value(&mut self, value: Color) {
        for c in 0..3 {
            let v = value[c] as f64;
            self.sum[c] = self.sum[c].saturating_add(to_fixed(v, SUM_SHIFT));
            self.sum_sq[c] = self.sum_sq[c].saturating_add(to_fixed(v * v, SQ_SHIFT));
        }
    }

    #[inline]
    pub fn add(&mut self, o: &PixelSums) {
        for c in 0..3 {
            self.sum[c] = self.sum[c].saturating_add(o.sum[c]);
            self.sum_sq[c] = self.sum_sq[c].saturating_add(o.sum_sq[c]);
        }
    }
}

/// Running sums per pixel; the mean and the variance of the mean come out at the end.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    sums: Vec<PixelSums>,
    count: Vec<u32>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        let n = width as usize * height as usize;
        Film { width, height, sums: vec![PixelSums::default(); n], count: vec![0; n] }
    }

    /// Bytes a film of this size holds (for refusing absurd resolutions up front).
    pub fn bytes_for(width: u64, height: u64) -> u64 {
        // sums, squares, counts, and the float images written at the end.
        width * height * (48 + 48 + 4 + 12 + 12 + 4)
    }

    /// Adds a tile's sums (the tile's pixels are disjoint from other tiles').
    pub fn merge_tile(&mut self, t: &FilmTile) {
        for ty in 0..t.height {
            for tx in 0..t.width {
                let k = (ty * t.width + tx) as usize;
                let i = ((t.y0 + ty) * self.width + t.x0 + tx) as usize;
                self.sums[i].add(&t.sums[k]);
                self.count[i] += t.count[k];
            }
        }
    }

    /// Adds another film's samples (the same size; e.g. another shard of the sample range).
    pub fn merge(&mut self, o: &Film) {
        assert_eq!((self.width, self.height), (o.width, o.height));
        for i in 0..self.count.len() {
            self.sums[i].add(&o.sums[i]);
            self.count[i] = self.count[i].saturating_add(o.count[i]);
        }
    }

    pub fn count(&self, i: usize) -> u32 {
        self.count[i]
    }

    /// Pixel `i`'s exact sums and sample count.
    pub fn pixel(&self, i: usize) -> (PixelSums, u32) {
        (self.sums[i], self.count[i])
    }

    /// Sets pixel `i`'s exact sums and sample count (a film read back from a file).
    pub fn set_pixel(&mut self, i: usize, sums: PixelSums, count: u32) {
        self.sums[i] = sums;
        self.count[i] = count;
    }

    /// Pixel `i`'s sums: Σ value and Σ value² per channel, and the sample count.
    pub fn sums(&self, i: usize) -> ([f64; 3], [f64; 3], u32) {
        let p = &self.sums[i];
        (p.sum.map(|x| from_fixed(x, SUM_SHIFT)), p.sum_sq.map(|x| from_fixed(x, SQ_SHIFT)), self.count[i])
    }

    /// A film holding given estimates: per pixel the mean, the variance of that mean and the
    /// number of samples behind it (so that [`Film::mean`] and [`Film::variance_of_mean`] give
    /// them back), for images combined from several renders with weights.
    pub fn from_estimates(width: u32, height: u32, mean: &[Color], var_of_mean: &[Color], count: &[u32]) -> Film {
        let mut f = Film::new(width, height);
        for i in 0..f.count.len() {
            let n = count[i] as f64;
            f.count[i] = count[i];
            for c in 0..3 {
                let m = mean[i][c] as f64;
                f.sums[i].sum[c] = to_fixed(m * n, SUM_SHIFT);
                // variance_of_mean = (Σx²/n − m²)/(n − 1).
                f.sums[i].sum_sq[c] = to_fixed(n * (m * m + var_of_mean[i][c] as f64 * (n - 1.0).max(0.0)), SQ_SHIFT);
            }
        }
        f
    }

    pub fn mean(&self, i: usize) -> Color {
        let n = self.count[i].max(1) as f64;
        let s = self.sums[i].sum.map(|x| from_fixed(x, SUM_SHIFT));
        Color::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32)
    }

    /// Variance of the pixel mean: s² / n with the unbiased sample variance s².
    pub fn variance_of_mean(&self, i: usize) -> Color {
        let n = self.count[i] as f64;
        if n < 2.0 {
            return Color::ZERO;
        }
        let (sum, sum_sq, _) = self.sums(i);
        let mut v = [0f32; 3];
        for (c, out) in v.iter_mut().enumerate() {
            let m = sum[c] / n;
            let var = ((sum_sq[c] / n - m * m) * n / (n - 1.0)).max(0.0);
            *out = (var / n) as f32;
        }
        Color::from(v)
    }

    pub fn mean_image(&self) -> Vec<Color> {
        (0..self.count.len()).map(|i| self.mean(i)).collect()
    }

    pub fn variance_image(&self) -> Vec<Color> {
        (0..self.count.len()).map(|i| self.variance_of_mean(i)).collect()
    }
}

/// The sums of one rectangle of the film, filled by one worker; merged into the film with
/// [`Film::merge_tile`] in a fixed tile order.
#[derive(Clone, Debug)]
pub struct FilmTile {
    pub x0: u32,
    pub y0: u32,
    pub width: u32,
    pub height: u32,
    sums: Vec<PixelSums>,
    count: Vec<u32>,
}

impl FilmTile {
    pub fn new(x0: u32, y0: u32, width: u32, height: u32) -> FilmTile {
        let n = (width * height) as usize;
        FilmTile { x0, y0, width, height, sums: vec![PixelSums::default(); n], count: vec![0; n] }
    }

    /// Adds one sample's value at film pixel (x, y), which must lie in the tile.
    #[inline]
    pub fn add(&mut self, x: u32, y: u32, value: Color) {
        let k = ((y - self.y0) * self.width + (x - self.x0)) as usize;
        self.sums[k].add_value(value);
        self.count[k] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    #[test]
    fn restricted_filters_keep_unit_mean_weight() {
        // At an edge pixel (image starting 0.5 pixel left of the centre) and at a corner pixel
        // one in from the edge, E[w] over the restricted density is 1 (5 SE + 1e-4, the
        // Gaussian table's quadrature), and no offset leaves the image.
        for filter in [Filter::Box, Filter::Tent { radius: 1.0 }, Filter::gaussian(0.5)] {
            for (lo, hi) in [(Vec2::new(-0.5, -2.0), Vec2::new(2.0, 2.0)), (Vec2::new(-1.5, -0.5), Vec2::new(0.5, 9.0))]
            {
                let n = 200_000;
                let mut s = Sampler::new(10, 0, 0);
                let (mut sw, mut sw2) = (0.0f64, 0.0f64);
                for _ in 0..n {
                    let u = s.next_2d();
                    let (o, w) = filter.sample_within(u, lo, hi, || s.next_2d());
                    assert!(o.x >= lo.x && o.x <= hi.x && o.y >= lo.y && o.y <= hi.y);
                    sw += w as f64;
                    sw2 += (w as f64).powi(2);
                }
                let mean = sw / n as f64;
                let se = ((sw2 / n as f64 - mean * mean).max(1e-12) / n as f64).sqrt();
                assert!((mean - 1.0).abs() < 5.0 * se + 1e-4, "{filter:?} {lo} {hi}: E[w] = {mean}");
            }
        }
    }

    #[test]
    fn filter_weights_have_unit_mean_and_right_spread() {
        // E[w] = 1 and E[w·x²] = ∫f x² / ∫f: checked against a direct quadrature, 5 SE.
        for filter in [Filter::Box, Filter::Tent { radius: 1.0 }, Filter::gaussian(0.5)] {
            let r = filter.radius();
            let n = 200_000;
            let mut s = Sampler::new(9, 0, 0);
            let (mut sw, mut sw2, mut sx2) = (0.0f64, 0.0f64, 0.0f64);
            for _ in 0..n {
                let (o, w) = filter.sample(s.next_2d());
                assert!(o.x.abs() <= r && o.y.abs() <= r);
                sw += w as f64;
                sw2 += (w as f64).powi(2);
                sx2 += w as f64 * (o.x as f64).powi(2);
            }
            let mean = sw / n as f64;
            let se = ((sw2 / n as f64 - mean * mean).max(1e-12) / n as f64).sqrt();
            assert!((mean - 1.0).abs() < 5.0 * se + 1e-6, "E[w] = {mean}");
            let f = |x: f64| match &filter {
                Filter::Box => 1.0,
                Filter::Tent { radius } => (1.0 - x.abs() / *radius as f64).max(0.0),
                Filter::Gaussian { stddev, .. } => gaussian_eval(x as f32, *stddev, r) as f64,
            };
            let m = 100_000;
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..m {
                let x = -(r as f64) + 2.0 * r as f64 * (i as f64 + 0.5) / m as f64;
                num += f(x) * x * x;
                den += f(x);
            }
            let exact = num / den;
            let got = sx2 / n as f64;
            assert!((got - exact).abs() < 0.01 * exact, "E[x²] {got} vs {exact}");
        }
    }

    #[test]
    fn fixed_point_is_exact_and_associative() {
        // Values with few mantissa bits at these scales are exact.
        for v in [0.0, 1.0, -2.5, 0.1f32 as f64, 3.0e9, 1e-9, -7.25e-3] {
            let x = to_fixed(v, SUM_SHIFT);
            assert!((from_fixed(x, SUM_SHIFT) - v).abs() <= v.abs() * 1e-15 + 2f64.powi(-64), "{v}");
        }
        assert_eq!(to_fixed(f64::MIN_POSITIVE / 2.0, SUM_SHIFT), 0);
        assert_eq!(to_fixed(1e300, SUM_SHIFT), 1i128 << 126);
        assert_eq!(to_fixed(-1e300, SUM_SHIFT), -(1i128 << 126));
        // Any grouping of the same samples gives the same sums (f64 sums would not).
        let mut s = Sampler::new(3, 0, 0);
        let vals: Vec<Color> = (0..1000).map(|_| Color::splat(s.next_1d().powi(8) * 1e3)).collect();
        let mut a = Film::new(1, 1);
        let mut t = FilmTile::new(0, 0, 1, 1);
        vals.iter().for_each(|v| t.add(0, 0, *v));
        a.merge_tile(&t);
        let mut b = Film::new(1, 1);
        for chunk in vals.rchunks(7) {
            let mut t = FilmTile::new(0, 0, 1, 1);
            chunk.iter().for_each(|v| t.add(0, 0, *v));
            let mut f = Film::new(1, 1);
            f.merge_tile(&t);
            b.merge(&f);
        }
        assert_eq!(a, b);
        let exact: f64 = vals.iter().map(|v| v.x as f64).sum::<f64>() / 1000.0;
        assert!((a.mean(0).x as f64 - exact).abs() <= exact * 1e-6);
    }

    #[test]
    fn film_mean_and_variance() {
        // A 3×2 film, a 2×1 tile at (1, 1): its samples land in pixels 4 and 5 only.
        let mut f = Film::new(3, 2);
        let mut t = FilmTile::new(1, 1, 2, 1);
        for v in [1.0, 2.0, 3.0, 4.0] {
            t.add(2, 1, Color::splat(v));
        }
        t.add(1, 1, Color::splat(7.0));
        f.merge_tile(&t);
        assert_eq!(f.mean(5), Color::splat(2.5));
        assert_eq!((f.count(4), f.count(5), f.count(0)), (1, 4, 0));
        assert_eq!(f.mean(4), Color::splat(7.0));
        // Sample variance 5/3, variance of the mean 5/12; one sample has no variance estimate.
        assert!((f.variance_of_mean(5).x - 5.0 / 12.0).abs() < 1e-6);
        assert_eq!(f.variance_of_mean(4), Color::ZERO);
        // Merging twice doubles the counts and keeps the mean.
        f.merge_tile(&t);
        assert_eq!((f.count(5), f.mean(5)), (8, Color::splat(2.5)));
    }
}
