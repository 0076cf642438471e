//! Microfacet distributions as Mitsuba 3 defines them (`microfacet.h`): Beckmann and GGX
//! (Trowbridge–Reitz), anisotropic through alpha_u (along the tangent x) and alpha_v, with
//! the separable Smith shadowing G = G1(wo)·G1(wi) and sampling of all normals (∝ D(m)·cos θm)
//! or of the normals visible from a direction (∝ G1(w, m)·max(0, w·m)·D(m) / cos θw; Heitz &
//! d'Eon 2014: stretch, sample the slope of the unit-roughness distribution, unstretch).
//! GGX visible slopes use Heitz's exact routine; Beckmann's use Jakob's numerical inversion.
//!
//! Directions are in the local shading frame (z = normal). Alphas are clamped to ≥ 1e-4.

use crate::math::{square_to_disk_concentric, Vec2, Vec3};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Distribution {
    Beckmann,
    Ggx,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub distribution: Distribution,
    pub alpha_u: f32,
    pub alpha_v: f32,
    /// Sample the visible normals (Mitsuba's default) rather than all normals.
    pub sample_visible: bool,
}

impl Microfacet {
    pub fn new(distribution: Distribution, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Microfacet {
        Microfacet { distribution, alpha_u: alpha_u.max(1e-4), alpha_v: alpha_v.max(1e-4), sample_visible }
    }

    /// The microfacet normal density D(m) (per unit projected area: ∫ D(m) cos θm dm = 1).
    pub fn d(&self, m: Vec3) -> f32 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let c2 = m.z * m.z;
        if m.z <= 0.0 {
            return 0.0;
        }
        let r = match self.distribution {
            Distribution::Beckmann => {
                (-((m.x / au).powi(2) + (m.y / av).powi(2)) / c2).exp() / (PI * au * av * c2 * c2)
            }
            Distribution::Ggx => {
                let t = (m.x / au).powi(2) + (m.y / av).powi(2) + c2;
                1.0 / (PI * au * av * t * t)
            }
        };
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }

    /// Smith's masking of direction v by microfacet m.
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy2 = (self.alpha_u * v.x).powi(2) + (self.alpha_v * v.y).powi(2);
        if xy2 == 0.0 {
            return 1.0;
        }
        let tan2 = xy2 / (v.z * v.z);
        match self.distribution {
            Distribution::Beckmann => {
                // Mitsuba's rational approximation of the Beckmann Smith term.
                let a = 1.0 / tan2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
                }
            }
            Distribution::Ggx => 2.0 / (1.0 + (1.0 + tan2).sqrt()),
        }
    }

    pub fn g(&self, wo: Vec3, wi: Vec3, m: Vec3) -> f32 {
        self.g1(wo, m) * self.g1(wi, m)
    }

    /// Density with which [`Microfacet::sample`] picks m seen from `wo` (per solid angle of m).
    pub fn pdf(&self, wo: Vec3, m: Vec3) -> f32 {
        if self.sample_visible {
            if wo.z == 0.0 {
                return 0.0;
            }
            self.d(m) * self.g1(wo, m) * wo.dot(m).abs() / wo.z
        } else {
            self.d(m) * m.z
        }
    }

    /// Samples a microfacet normal (wo above the surface) and returns it with its pdf.
    pub fn sample(&self, wo: Vec3, u: Vec2) -> (Vec3, f32) {
        if !self.sample_visible {
            return self.sample_all(u);
        }
        let (au, av) = (self.alpha_u, self.alpha_v);
        // Stretch to unit roughness.
        let wi_p = Vec3::new(au * wo.x, av * wo.y, wo.z).normalize();
        let sin2 = 1.0 - wi_p.z * wi_p.z;
        let (sin_phi, cos_phi) = if sin2 <= 4.0 * f32::EPSILON {
            (0.0, 1.0)
        } else {
            let s = sin2.sqrt();
            ((wi_p.y / s).clamp(-1.0, 1.0), (wi_p.x / s).clamp(-1.0, 1.0))
        };
        let slope = match self.distribution {
            Distribution::Ggx => ggx_visible_slope(wi_p.z, u),
            Distribution::Beckmann => beckmann_visible_slope(wi_p.z, u),
        };
        // Rotate and unstretch.
        let sx = (cos_phi * slope.x - sin_phi * slope.y) * au;
        let sy = (sin_phi * slope.x + cos_phi * slope.y) * av;
        let m = Vec3::new(-sx, -sy, 1.0).normalize();
        if !m.is_finite() {
            // u on the edge of the visible disk (p·(sin θ, cos θ) = 0 in `ggx_visible_slope`):
            // an infinite slope, a normal at the horizon, where D = 0. Measure zero; callers
            // treat a zero pdf as no sample (or evaluate the pdf of what they make of m).
            return (Vec3::Z, 0.0);
        }
        (m, self.pdf(wo, m))
    }

    fn sample_all(&self, u: Vec2) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let (sin_phi, cos_phi, alpha2) = if au == av {
            let (s, c) = (2.0 * PI * u.y).sin_cos();
            (s, c, au * au)
        } else {
            let tmp = av / au * (2.0 * PI * u.y).tan();
            let c = (1.0 / (tmp * tmp + 1.0).sqrt()).copysign((u.y - 0.5).abs() - 0.25);
            let s = c * tmp;
            (s, c, 1.0 / ((c / au).powi(2) + (s / av).powi(2)))
        };
        let cos_t = match self.distribution {
            Distribution::Beckmann => 1.0 / (1.0 - alpha2 * (1.0 - u.x).ln()).sqrt(),
            Distribution::Ggx => 1.0 / (1.0 + alpha2 * u.x / (1.0 - u.x)).sqrt(),
        };
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let m = Vec3::new(cos_phi * sin_t, sin_phi * sin_t, cos_t);
        (m, self.d(m) * m.z)
    }
}

/// A slope of the unit-roughness GGX distribution of normals visible from a direction with
/// cosine `cos_i` in the x–z plane (Heitz, "A simpler and exact sampling routine for the GGX
/// distribution of visible normals", 2017).
fn ggx_visible_slope(cos_i: f32, u: Vec2) -> Vec2 {
    let mut p = square_to_disk_concentric(u);
    let s = 0.5 * (1.0 + cos_i);
    p.y = (1.0 - s) * (1.0 - p.x * p.x).max(0.0).sqrt() + s * p.y;
    let (x, y) = (p.x, p.y);
    let z = (1.0 - p.length_squared()).max(0.0).sqrt();
    let sin_i = (1.0 - cos_i * cos_i).max(0.0).sqrt();
    let norm = 1.0 / (sin_i * y + cos_i * z);
    Vec2::new((cos_i * y - sin_i * z) * norm, x * norm)
}

/// A slope of the unit-roughness Beckmann distribution of visible normals, by Jakob's
/// numerical inversion of the visible-slope CDF (three Newton steps).
fn beckmann_visible_slope(cos_i: f32, u: Vec2) -> Vec2 {
    let ux = u.x.clamp(1e-6, 1.0 - 1e-6);
    let sin_i = (1.0 - cos_i * cos_i).max(0.0).sqrt();
    let tan_i = sin_i / cos_i;
    let cot_i = 1.0 / tan_i;
    // A first guess from an approximation of the inverse CDF, then Newton on the exact one.
    let max_val = erf(cot_i);
    let inv_sqrt_pi = 1.0 / PI.sqrt();
    let target = ux * (1.0 + max_val + inv_sqrt_pi * tan_i * (-cot_i * cot_i).exp());
    let mut x = max_val - (max_val + 1.0) * erf((-ux.ln()).sqrt());
    for _ in 0..3 {
        let slope = erfinv(x);
        let value = 1.0 + x + inv_sqrt_pi * tan_i * (-slope * slope).exp() - target;
        let deriv = 1.0 - slope * tan_i;
        x -= value / deriv;
    }
    let x = x.clamp(-1.0 + 1e-6, 1.0 - 1e-6);
    Vec2::new(erfinv(x), erfinv(2.0 * u.y - 1.0))
}

/// The error function, from the Chebyshev fit of erfc in Numerical Recipes (fractional error
/// below 1.2e-7), evaluated in f64.
pub fn erf(x: f32) -> f32 {
    let x = x as f64;
    let t = 1.0 / (1.0 + 0.5 * x.abs());
    let y = 1.0
        - t * (-x * x - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    (if x >= 0.0 { y } else { -y }) as f32
}

/// The inverse error function (Giles, "Approximating the erfinv function", single precision;
/// the coefficients as published).
#[allow(clippy::excessive_precision)]
pub fn erfinv(x: f32) -> f32 {
    let w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 {
        let w = w - 2.5;
        let mut p = 2.810_226_36e-08f32;
        for c in [
            3.432_739_39e-07,
            -3.523_387_7e-06,
            -4.391_506_54e-06,
            0.000_218_580_87,
            -0.001_253_725_03,
            -0.004_177_681_64,
            0.246_640_727,
            1.501_409_41,
        ] {
            p = c + p * w;
        }
        p
    } else {
        let w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_257f32;
        for c in [
            0.000_100_950_558,
            0.001_349_343_22,
            -0.003_673_428_44,
            0.005_739_507_73,
            -0.007_622_461_3,
            0.009_438_870_47,
            1.001_674_06,
            2.832_976_82,
        ] {
            p = c + p * w;
        }
        p
    };
    p * x
}

/// Entries of the tables over cos θ (at i/(TABLE − 1)) of the rough coated and dielectric models.
pub const TABLE: usize = 64;
/// Quadrature resolution per dimension of the visible-normal integrals.
pub const QUAD: usize = 48;

/// E over normals visible from `wi` of `f(m)`, by a QUAD² product rule over the sampler's square.
pub fn visible_mean(distr: &Microfacet, wi: Vec3, f: impl Fn(Vec3) -> f32) -> f32 {
    // A midpoint rule after the smoothstep substitution u = t²(3 − 2t) in each dimension
    // (weight 6t(1 − t)): it crowds the nodes towards the square's edges, which the sampler
    // maps to the distribution's tails, where a plain midpoint rule loses percents of a GGX
    // lobe's Fresnel-weighted mass.
    let node = |i: usize| {
        let t = (i as f64 + 0.5) / QUAD as f64;
        ((t * t * (3.0 - 2.0 * t)) as f32, 6.0 * t * (1.0 - t))
    };
    let mut sum = 0.0f64;
    for a in 0..QUAD {
        let (ua, wa) = node(a);
        for b in 0..QUAD {
            let (ub, wb) = node(b);
            let (m, pdf) = distr.sample(wi, Vec2::new(ua, ub));
            if pdf > 0.0 {
                sum += f(m) as f64 * wa * wb;
            }
        }
    }
    (sum / (QUAD * QUAD) as f64) as f32
}

pub fn lerp_table(t: &[f32; TABLE], mu: f32) -> f32 {
    let x = mu.clamp(0.0, 1.0) * (TABLE - 1) as f32;
    let i = (x as usize).min(TABLE - 2);
    let f = x - i as f32;
    t[i] * (1.0 - f) + t[i + 1] * f
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chi2::chi2_sphere_theta;
    use crate::sampler::Sampler;

    fn cases() -> Vec<Microfacet> {
        let mut v = Vec::new();
        for d in [Distribution::Beckmann, Distribution::Ggx] {
            for (au, av) in [(0.1, 0.1), (0.5, 0.5), (0.3, 0.08), (1.0, 1.0)] {
                for vis in [true, false] {
                    v.push(Microfacet::new(d, au, av, vis));
                }
            }
        }
        v
    }

    #[test]
    fn a_sample_at_the_edge_of_the_visible_disk_is_no_sample_not_a_nan() {
        // Found rendering Veach's door (a GGX conductor, α = 0.1): this u lands where
        // y·sin θ + z·cos θ = 0 in the visible-slope mapping, an infinite slope.
        let m = Microfacet::new(Distribution::Ggx, 0.1, 0.1, true);
        let wo = Vec3::new(0.9585551, 0.062486243, 0.27797055);
        let (h, pdf) = m.sample(wo, Vec2::new(0.4887674, 5.9604645e-8));
        assert!(h.is_finite() && !pdf.is_nan(), "{h} {pdf}");
        let c = crate::bsdf::RoughConductor { distr: m, eta_k: None, specular_reflectance: crate::math::Color::ONE };
        assert!(c
            .sample(wo, Vec2::new(0.4887674, 5.9604645e-8))
            .is_none_or(|s| s.wi.is_finite() && s.weight.is_finite()));
    }

    #[test]
    fn erf_and_erfinv_invert() {
        for x in [-0.99f32, -0.5, -0.1, 0.0, 0.2, 0.7, 0.999] {
            assert!((erf(erfinv(x)) - x).abs() < 2e-5, "{x}");
        }
        assert!((erf(1.0) - 0.842_700_8).abs() < 1e-6);
    }

    #[test]
    fn normals_are_normalised_and_projected_area_is_one() {
        // ∫ D(m) cos θm dm = 1, and for visible normals ∫ G1(w,m) max(0, w·m) D(m) dm = cos θw,
        // by a fine midpoint rule over the hemisphere (tolerance: the rule's error, 1%).
        for m in cases() {
            let n = 400;
            let (mut a, mut b) = (0.0f64, 0.0f64);
            let w = Vec3::new(0.6, -0.2, 0.5).normalize();
            for i in 0..n {
                for j in 0..2 * n {
                    let z = (i as f64 + 0.5) / n as f64;
                    let phi = (j as f64 + 0.5) / (2 * n) as f64 * 2.0 * std::f64::consts::PI;
                    let r = (1.0 - z * z).sqrt();
                    let h = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                    let dw = (1.0 / n as f64) * (2.0 * std::f64::consts::PI / (2 * n) as f64);
                    a += (m.d(h) * h.z) as f64 * dw;
                    b += (m.g1(w, h) * w.dot(h).max(0.0) * m.d(h)) as f64 * dw;
                }
            }
            if m.alpha_u >= 0.3 {
                assert!((a - 1.0).abs() < 0.01, "{m:?}: ∫D cos = {a}");
                // Smith's G1 is exact only for its own distribution; Mitsuba's Beckmann G1 is an
                // approximation, hence the looser bound there.
                let tol = if m.distribution == Distribution::Ggx { 0.01 } else { 0.02 };
                assert!((b / w.z as f64 - 1.0).abs() < tol, "{m:?}: visible ∫ = {}", b / w.z as f64);
            }
        }
    }

    #[test]
    fn sampling_matches_pdf_chi2() {
        for (k, m) in cases().into_iter().enumerate() {
            for wo in
                [Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.7, 0.1, 0.5).normalize(), Vec3::new(-0.2, 0.9, 0.15).normalize()]
            {
                let mut s = Sampler::new(21, k as u64, 0);
                // Cells equal in θ resolve the peak of sharp lobes; a sampled normal of zero
                // pdf (an exact tie with the visibility boundary, u = 0) is discarded.
                let sample = |_| {
                    let (h, pdf) = m.sample(wo, s.next_2d());
                    (pdf > 0.0).then_some(h)
                };
                let r = chi2_sphere_theta(500_000, 80, 160, 6, sample, |h| m.pdf(wo, h) as f64);
                assert!(r.p_value > 1e-3, "{m:?} wo={wo}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
                assert!((r.pdf_integral - 1.0).abs() < 5e-3, "{m:?} wo={wo}: ∫pdf {}", r.pdf_integral);
            }
        }
    }

    #[test]
    fn sample_reports_its_pdf() {
        for m in cases() {
            let wo = Vec3::new(0.3, 0.4, 0.6).normalize();
            let mut s = Sampler::new(5, 0, 0);
            for _ in 0..1000 {
                let (h, pdf) = m.sample(wo, s.next_2d());
                assert!((h.length() - 1.0).abs() < 1e-4);
                let p = m.pdf(wo, h);
                assert!((p - pdf).abs() <= 1e-3 * p.max(1.0), "{m:?}: {pdf} vs {p}");
            }
        }
    }
}
