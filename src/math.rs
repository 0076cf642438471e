//! Small numeric helpers shared by the whole renderer: colours, orthonormal frames,
//! floating-point error bounds (pbrt's γ(n)) and the sampling warps used by BSDFs and lights.
//!
//! Colours are linear RGB in a `glam::Vec3`; there is no spectral mode.

pub use glam::{Mat3, Mat4, Vec2, Vec3};
use std::f32::consts::PI;

/// Linear RGB radiance or reflectance.
pub type Color = Vec3;

pub const INV_PI: f32 = 1.0 / PI;
pub const INV_4PI: f32 = 1.0 / (4.0 * PI);

/// Machine epsilon for f32 rounding (half an ulp of 1), as in pbrt.
pub const MACHINE_EPS: f32 = f32::EPSILON * 0.5;

/// γ(n) = nε / (1 − nε): the bound on the relative error of n chained f32 operations.
#[inline]
pub fn gamma(n: i32) -> f32 {
    (n as f32 * MACHINE_EPS) / (1.0 - n as f32 * MACHINE_EPS)
}

/// Largest channel.
#[inline]
pub fn max_comp(c: Color) -> f32 {
    c.x.max(c.y).max(c.z)
}

/// The mean of the three channels (Mitsuba's `mean()` of an RGB value).
#[inline]
pub fn channel_mean(c: Color) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// Rec. 709 luminance.
#[inline]
pub fn luminance(c: Color) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}

#[inline]
pub fn is_finite3(c: Vec3) -> bool {
    c.x.is_finite() && c.y.is_finite() && c.z.is_finite()
}

/// The next representable f32 above / below `v` (used to round offset ray origins outward).
#[inline]
pub fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    let bits = if v >= 0.0 { bits + 1 } else { bits - 1 };
    f32::from_bits(bits)
}

#[inline]
pub fn next_float_down(v: f32) -> f32 {
    if v.is_infinite() && v < 0.0 {
        return v;
    }
    let v = if v == 0.0 { -0.0 } else { v };
    let bits = v.to_bits();
    let bits = if v > 0.0 { bits - 1 } else { bits + 1 };
    f32::from_bits(bits)
}

/// An orthonormal frame whose z axis is a given unit normal (Duff et al. 2017).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }
    /// The frame around n whose first tangent is `dpdu` made orthogonal to n (Gram–Schmidt),
    /// as Mitsuba builds its shading frame from ∂p/∂u; `from_normal` if that degenerates.
    #[inline]
    pub fn with_tangent(n: Vec3, dpdu: Vec3) -> Frame {
        let s = dpdu - n * n.dot(dpdu);
        let l2 = s.length_squared();
        if !(l2 > 1e-20 && l2.is_finite()) {
            return Frame::from_normal(n);
        }
        let s = s / l2.sqrt();
        Frame { s, t: n.cross(s), n }
    }
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

/// Power heuristic with β = 2 for two strategies with one sample each.
#[inline]
pub fn power_heuristic(pdf_a: f32, pdf_b: f32) -> f32 {
    let a2 = pdf_a * pdf_a;
    let b2 = pdf_b * pdf_b;
    if a2 == 0.0 {
        return 0.0;
    }
    if !a2.is_finite() {
        return 1.0;
    }
    a2 / (a2 + b2)
}

/// (sin x, cos x) for |x| ≤ π/4, by polynomials (sin to x⁷, cos to x⁸, least-squares
/// fits on Chebyshev nodes of the interval): within 4.3e-8 and 7.3e-8 of the exact values
/// there (libm's f32 sine: 3.7e-8), without libm's call and range reduction. Sampling
/// routines whose angle already lies in an octant use it.
#[inline]
pub fn sin_cos_octant(x: f32) -> (f32, f32) {
    let x2 = x * x;
    let s = x + x * x2 * (-0.166_666_51 + x2 * (0.008_331_958 + x2 * -0.000_194_934_97));
    let c = 1.0 - 0.5 * x2 + x2 * x2 * (0.041_666_646 + x2 * (-0.001_388_734_2 + x2 * 2.443_585_3e-5));
    (s, c)
}

/// Concentric map of the unit square to the unit disk (Shirley & Chiu).
pub fn square_to_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    if o.x.abs() > o.y.abs() {
        // θ = π/4 · y/x, in [−π/4, π/4].
        let (s, c) = sin_cos_octant((PI / 4.0) * (o.y / o.x));
        Vec2::new(o.x * c, o.x * s)
    } else {
        // θ = π/2 − φ with φ = π/4 · x/y in [−π/4, π/4]: cos θ = sin φ, sin θ = cos φ.
        let (s, c) = sin_cos_octant((PI / 4.0) * (o.x / o.y));
        Vec2::new(o.y * s, o.y * c)
    }
}

/// Cosine-weighted hemisphere about +z; pdf = cos θ / π.
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_disk_concentric(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Uniform direction on the unit sphere; pdf = 1 / 4π.
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Uniform direction in the cone of half-angle acos(cos_max) about +z; pdf = 1 / (2π(1 − cos_max)).
pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos_t = (1.0 - u.x) + u.x * cos_max;
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Uniform barycentrics on a triangle (returns b1, b2), area-preserving (Heitz 2019 style fold).
pub fn square_to_triangle(u: Vec2) -> (f32, f32) {
    let su0 = u.x.sqrt();
    (1.0 - su0, u.y * su0)
}

/// A discrete distribution with a CDF table, sampled by inversion: a guide table (Chen and
/// Asau's cutpoints: for each of ⌈n/4⌉ equal steps of u, the first entry whose CDF exceeds
/// it) narrows the search to a few entries, so that sampling a large table touches two or
/// three cache lines instead of a binary search's dozen. The index found is the binary
/// search's, always.
#[derive(Clone, Debug, Default)]
pub struct Distribution1D {
    /// (CDF, pmf) of each entry, side by side: a sample reads both from one cache line.
    entries: Vec<[f32; 2]>,
    guide: Vec<u32>,
    total: f64,
}

/// Entries per guide step.
const GUIDE_EVERY: usize = 4;
/// Entries per guide step of [`DistributionRows`].
const ROW_GUIDE_EVERY: usize = 16;

/// Appends the tables of `weights` (its (CDF, pmf) entries and its guide of ⌈n/every⌉ + 1
/// cutpoints) to `entries` and `guide` and returns its total; appends nothing and returns
/// None when the weights sum to zero.
fn build_tables<G: Cut>(weights: &[f32], every: usize, entries: &mut Vec<[f32; 2]>, guide: &mut Vec<G>) -> Option<f64> {
    let total: f64 = weights.iter().map(|&w| w.max(0.0) as f64).sum();
    if total <= 0.0 || !total.is_finite() {
        return None;
    }
    let start = entries.len();
    let mut acc = 0.0f64;
    for &w in weights {
        acc += w.max(0.0) as f64;
        entries.push([(acc / total) as f32, (w.max(0.0) as f64 / total) as f32]);
    }
    entries.last_mut().unwrap()[0] = 1.0;
    let cdf = &entries[start..];
    let m = cdf.len().div_ceil(every);
    let mut i = 0usize;
    for j in 0..=m {
        let t = j as f32 / m as f32;
        while i < cdf.len() && cdf[i][0] <= t {
            i += 1;
        }
        guide.push(G::of(i));
    }
    Some(total)
}

/// A guide table's entry: an index into the entries.
trait Cut: Copy {
    fn of(i: usize) -> Self;
    fn get(self) -> usize;
}

impl Cut for u32 {
    #[inline]
    fn of(i: usize) -> u32 {
        i as u32
    }
    #[inline]
    fn get(self) -> usize {
        self as usize
    }
}

impl Cut for u16 {
    #[inline]
    fn of(i: usize) -> u16 {
        i as u16
    }
    #[inline]
    fn get(self) -> usize {
        self as usize
    }
}

/// One distribution's tables, borrowed: what sampling reads.
#[derive(Clone, Copy)]
struct Tables<'a, G> {
    entries: &'a [[f32; 2]],
    guide: &'a [G],
}

impl<G: Cut> Tables<'_, G> {
    /// The first index whose CDF exceeds `u` (the CDF's length if none): searched between the
    /// guide entries of u's step, checked against the neighbours (so a u that rounding puts in
    /// the wrong step falls back to the whole table).
    #[inline]
    fn first_above(self, u: f32) -> usize {
        let (lo, hi) = self.step(u);
        let cdf = |i: usize| self.entries[i][0];
        let fits = (lo == 0 || cdf(lo - 1) <= u) && lo <= hi && cdf(hi) > u;
        if !(u >= 0.0 && fits) {
            return self.entries.partition_point(|e| e[0] <= u);
        }
        lo + self.entries[lo..=hi].partition_point(|e| e[0] <= u)
    }

    /// The guide's cutpoints around `u`'s step: the entries `first_above` searches first.
    #[inline]
    fn step(self, u: f32) -> (usize, usize) {
        let m = self.guide.len() - 1;
        let j = ((u * m as f32) as usize).min(m - 1);
        (self.guide[j].get(), self.guide[j + 1].get().min(self.entries.len() - 1))
    }

    /// Samples an index with probability pmf(i); returns (index, u remapped to [0,1)).
    #[inline]
    fn sample(self, u: f32) -> (usize, f32) {
        let n = self.entries.len();
        if n == 1 {
            return (0, u);
        }
        let mut i = self.first_above(u).min(n - 1);
        // Skip zero-probability entries that share a CDF value.
        while self.entries[i][1] == 0.0 && i + 1 < n {
            i += 1;
        }
        let lo = if i == 0 { 0.0 } else { self.entries[i - 1][0] };
        let p = self.entries[i][1];
        let ur = if p > 0.0 { ((u - lo) / p).clamp(0.0, 1.0 - f32::EPSILON) } else { 0.0 };
        (i, ur)
    }
}

impl Distribution1D {
    /// Builds from non-negative weights. Returns None when the weights sum to zero.
    pub fn new(weights: &[f32]) -> Option<Self> {
        let (mut entries, mut guide) = (Vec::with_capacity(weights.len()), Vec::new());
        let total = build_tables(weights, GUIDE_EVERY, &mut entries, &mut guide)?;
        Some(Distribution1D { entries, guide, total })
    }
    pub fn len(&self) -> usize {
        self.entries.len()
    }
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
    pub fn total(&self) -> f64 {
        self.total
    }
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.entries[i][1]
    }

    #[inline]
    fn tables(&self) -> Tables<'_, u32> {
        Tables { entries: &self.entries, guide: &self.guide }
    }

    #[cfg(test)]
    fn first_above(&self, u: f32) -> usize {
        self.tables().first_above(u)
    }

    /// Samples an index with probability pmf(i); returns (index, u remapped to [0,1)).
    #[inline]
    pub fn sample(&self, u: f32) -> (usize, f32) {
        self.tables().sample(u)
    }
}

/// Rows of distributions of one length (an environment map's cells, row by row), each
/// sampled as a [`Distribution1D`] of its weights is, bit for bit, from two flat tables: a
/// sample of row r reads r's guide and entries and no per-row header. The guide is coarser
/// (a cutpoint per 16 entries, as u16): a 2048 × 1023 map's guides take 264 KB, which stays
/// in a core's L2, where a guide per 4 entries as u32 took 2 MB and a cache miss per sample
/// (the living room's sky: 0.94× the render time). The entries searched between two
/// cutpoints are about two cache lines.
#[derive(Clone, Debug, Default)]
pub struct DistributionRows {
    len: usize,
    guide_len: usize,
    entries: Vec<[f32; 2]>,
    guides: Vec<u16>,
    /// Whether each row has positive weight (the others' tables are zeros, never read).
    valid: Vec<bool>,
}

impl DistributionRows {
    /// `rows` rows of `len` ≥ 1 weights each, row r's from `weights(r)`.
    pub fn new(rows: usize, len: usize, mut weights: impl FnMut(usize) -> Vec<f32>) -> DistributionRows {
        assert!((1..=u16::MAX as usize).contains(&len), "rows of 1 to 65535 entries");
        let guide_len = len.div_ceil(ROW_GUIDE_EVERY) + 1;
        let mut d = DistributionRows {
            len,
            guide_len,
            entries: Vec::with_capacity(rows * len),
            guides: Vec::with_capacity(rows * guide_len),
            valid: Vec::with_capacity(rows),
        };
        for r in 0..rows {
            let w = weights(r);
            assert_eq!(w.len(), len);
            let ok = build_tables(&w, ROW_GUIDE_EVERY, &mut d.entries, &mut d.guides).is_some();
            if !ok {
                d.entries.resize((r + 1) * len, [0.0; 2]);
                d.guides.resize((r + 1) * guide_len, 0);
            }
            d.valid.push(ok);
        }
        d
    }

    #[inline]
    fn row(&self, r: usize) -> Option<Tables<'_, u16>> {
        self.valid[r].then(|| Tables {
            entries: &self.entries[r * self.len..(r + 1) * self.len],
            guide: &self.guides[r * self.guide_len..(r + 1) * self.guide_len],
        })
    }

    /// Samples an index of row `r` (None where the row has no weight).
    #[inline]
    pub fn sample(&self, r: usize, u: f32) -> Option<(usize, f32)> {
        Some(self.row(r)?.sample(u))
    }

    /// Starts loading the entries a [`DistributionRows::sample`] of row `r` at `u` reads
    /// (a hint: no effect on results), so that their cache miss overlaps the caller's work;
    /// returns the range of indices the sample will fall in, but for rounding (None where
    /// the row has no weight).
    #[inline]
    pub fn prefetch(&self, r: usize, u: f32) -> Option<(usize, usize)> {
        let t = self.row(r)?;
        let (lo, hi) = t.step(u);
        // From the entry before the step's first: `first_above` reads its CDF too.
        let lo = lo.saturating_sub(1).min(hi);
        // Every cache line of the entries between (8 per line), at most four.
        for k in (lo..=hi.min(lo + 24)).step_by(8) {
            prefetch(&t.entries[k]);
        }
        prefetch(&t.entries[hi]);
        Some((lo, hi))
    }

    /// The probability of index `i` in row `r` (0 where the row has no weight).
    #[inline]
    pub fn pmf(&self, r: usize, i: usize) -> f32 {
        if self.valid[r] {
            self.entries[r * self.len + i][1]
        } else {
            0.0
        }
    }
}

/// Asks the CPU to start loading the cache line of `x` (a hint: no effect on results).
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally; the address is a valid reference.
    unsafe {
        core::arch::x86_64::_mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(x as *const T as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Exact unpolarised Fresnel reflectance of a dielectric interface.
/// `cos_i` is the cosine on the incident side (may be negative: then the ray is inside),
/// `eta` = n_inside / n_outside. Returns (F, cos_t, eta_it, eta_ti) as in Mitsuba's
/// `fresnel()`: cos_t carries the sign for the transmitted direction.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32, f32, f32) {
    if eta == 1.0 {
        return (0.0, -cos_i, 1.0, 1.0);
    }
    let outside = cos_i >= 0.0;
    let eta_it = if outside { eta } else { 1.0 / eta };
    let eta_ti = 1.0 / eta_it;
    let cos_t_sqr = 1.0 - eta_ti * eta_ti * (1.0 - cos_i * cos_i);
    let cos_i_abs = cos_i.abs();
    if cos_t_sqr <= 0.0 {
        return (1.0, 0.0, eta_it, eta_ti);
    }
    let cos_t_abs = cos_t_sqr.sqrt();
    let a_s = (cos_i_abs - eta_it * cos_t_abs) / (cos_i_abs + eta_it * cos_t_abs);
    let a_p = (eta_it * cos_i_abs - cos_t_abs) / (eta_it * cos_i_abs + cos_t_abs);
    let r = 0.5 * (a_s * a_s + a_p * a_p);
    let cos_t = if outside { -cos_t_abs } else { cos_t_abs };
    (r, cos_t, eta_it, eta_ti)
}

/// Fresnel reflectance of a conductor with complex index eta + ik (per channel), unpolarised.
pub fn fresnel_conductor(cos_i: f32, eta: Color, k: Color) -> Color {
    let f = |eta: f32, k: f32| -> f32 {
        let c = cos_i.clamp(0.0, 1.0);
        let c2 = c * c;
        let s2 = 1.0 - c2;
        let eta2 = eta * eta;
        let k2 = k * k;
        let t0 = eta2 - k2 - s2;
        let a2b2 = (t0 * t0 + 4.0 * eta2 * k2).max(0.0).sqrt();
        let t1 = a2b2 + c2;
        let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
        let t2 = 2.0 * c * a;
        let rs = (t1 - t2) / (t1 + t2);
        let t3 = c2 * a2b2 + s2 * s2;
        let t4 = t2 * s2;
        let rp = rs * (t3 - t4) / (t3 + t4);
        0.5 * (rp + rs)
    };
    Color::new(f(eta.x, k.x), f(eta.y, k.y), f(eta.z, k.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The octant sine and cosine against f64's on 10⁶ + 1 points of [−π/4, π/4] (both ends
    /// included): within 1e-7, a little more than the 4.3e-8 and 7.3e-8 measured when the
    /// polynomials were fitted (so a wrong coefficient fails, the fit's own error does not);
    /// and the concentric map they serve keeps its radius.
    #[test]
    fn sin_cos_octant_is_sin_and_cos() {
        let n = 1_000_000;
        let (mut es, mut ec) = (0f64, 0f64);
        for i in 0..=n {
            let x = (-PI / 4.0) + (PI / 2.0) * (i as f32 / n as f32);
            let x = x.clamp(-PI / 4.0, PI / 4.0);
            let (s, c) = sin_cos_octant(x);
            es = es.max((s as f64 - (x as f64).sin()).abs());
            ec = ec.max((c as f64 - (x as f64).cos()).abs());
        }
        assert!(es < 1e-7 && ec < 1e-7, "sin error {es:e}, cos error {ec:e}");
        for i in 0..=200 {
            for j in 0..=200 {
                let u = Vec2::new(i as f32 / 200.0, j as f32 / 200.0);
                let d = square_to_disk_concentric(u);
                let o = 2.0 * u - Vec2::ONE;
                let r = o.x.abs().max(o.y.abs());
                assert!((d.length() - r).abs() < 2e-7, "{u:?}: |d| {} against r {r}", d.length());
            }
        }
    }

    #[test]
    fn frame_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.5, 0.8).normalize(), Vec3::X] {
            let f = Frame::from_normal(n);
            assert!(f.s.dot(f.t).abs() < 1e-6 && f.s.dot(f.n).abs() < 1e-6);
            assert!((f.s.length() - 1.0).abs() < 1e-6 && (f.t.length() - 1.0).abs() < 1e-6);
            let v = Vec3::new(0.1, 0.2, 0.3);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-6);
        }
    }

    #[test]
    fn fresnel_limits() {
        // Normal incidence: ((n-1)/(n+1))^2.
        let (f, _, _, _) = fresnel_dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        // Total internal reflection from inside at grazing angles.
        let (f, _, _, _) = fresnel_dielectric(-0.1, 1.5);
        assert_eq!(f, 1.0);
        // A conductor with k = 0 is a dielectric.
        let c = fresnel_conductor(0.7, Color::splat(1.5), Color::ZERO);
        let (fd, _, _, _) = fresnel_dielectric(0.7, 1.5);
        assert!((c.x - fd).abs() < 1e-5);
    }

    #[test]
    fn distribution_samples_pmf() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0]).unwrap();
        assert_eq!(d.sample(0.1).0, 0);
        assert_eq!(d.sample(0.25).0, 2);
        assert_eq!(d.sample(0.99).0, 2);
        assert!((d.pmf(2) - 0.75).abs() < 1e-7);
        assert!(Distribution1D::new(&[0.0, 0.0]).is_none());
    }

    #[test]
    fn the_guide_table_finds_what_the_binary_search_finds() {
        // Tables with long runs of zeros, weights 10⁻⁹ next to 1 (equal f32 CDF entries), a
        // single entry and 2048 entries; u at random, at every CDF value and just below it,
        // at 0 and at 1 − ε: the guided index is the full binary search's.
        let mut s = crate::sampler::Sampler::new(5, 0, 0);
        for n in [1usize, 2, 3, 5, 17, 100, 2048] {
            for kind in 0..3 {
                let w: Vec<f32> = (0..n)
                    .map(|i| match kind {
                        0 => s.next_1d(),
                        1 => {
                            if i % 7 < 4 {
                                0.0
                            } else {
                                s.next_1d()
                            }
                        }
                        _ => {
                            if i % 3 == 0 {
                                1.0
                            } else {
                                1e-9
                            }
                        }
                    })
                    .collect();
                let Some(d) = Distribution1D::new(&w) else { continue };
                let mut us: Vec<f32> = (0..2000).map(|_| s.next_1d()).collect();
                for c in d.entries.iter().map(|e| e[0]) {
                    us.extend([c, next_float_down(c), next_float_up(c).min(1.0 - f32::EPSILON)]);
                }
                us.extend([0.0, 1.0 - f32::EPSILON]);
                for u in us {
                    let full = d.entries.partition_point(|e| e[0] <= u);
                    assert_eq!(d.first_above(u), full, "n {n} kind {kind} u {u}");
                }
            }
        }
    }

    #[test]
    fn rows_sample_as_their_own_distributions_do() {
        // Rows of random weights, with zero runs, with weights 10⁻⁹ next to 1, and one of all
        // zeros, of 1, 37 and 2048 entries (the rows' guide is coarser than a Distribution1D's):
        // every row samples and weighs each u (random, at every CDF value and beside it, 0 and
        // 1 − ε) exactly as a Distribution1D of its weights does.
        let mut s = crate::sampler::Sampler::new(6, 0, 0);
        for len in [1usize, 37, 2048] {
            let rows = 7;
            let w: Vec<Vec<f32>> = (0..rows)
                .map(|r| {
                    (0..len)
                        .map(|i| match r {
                            3 => 0.0,
                            5 if i % 5 < 3 => 0.0,
                            6 if i % 3 != 0 => 1e-9,
                            6 => 1.0,
                            _ => s.next_1d(),
                        })
                        .collect()
                })
                .collect();
            let d = DistributionRows::new(rows, len, |r| w[r].clone());
            for (r, wr) in w.iter().enumerate() {
                let one = Distribution1D::new(wr);
                assert_eq!(one.is_some(), wr.iter().any(|&x| x > 0.0));
                let mut us: Vec<f32> = (0..500).map(|_| s.next_1d()).collect();
                if let Some(o) = &one {
                    for c in o.entries.iter().map(|e| e[0]) {
                        us.extend([c, next_float_down(c), next_float_up(c).min(1.0 - f32::EPSILON)]);
                    }
                }
                us.extend([0.0, 1.0 - f32::EPSILON]);
                for u in us {
                    assert_eq!(d.sample(r, u), one.as_ref().map(|o| o.sample(u)), "len {len} row {r} u {u}");
                }
                for i in 0..len {
                    assert_eq!(d.pmf(r, i), one.as_ref().map_or(0.0, |o| o.pmf(i)));
                }
            }
        }
    }

    #[test]
    fn next_float() {
        assert!(next_float_up(1.0) > 1.0 && next_float_down(1.0) < 1.0);
        assert!(next_float_up(0.0) > 0.0 && next_float_down(0.0) < 0.0);
    }
}
