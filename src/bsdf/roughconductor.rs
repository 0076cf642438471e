//! Rough conductor (Mitsuba's `roughconductor`): a Torrance–Sparrow microfacet reflection
//! lobe f = F(wo·h) D(h) G(wo, wi, h) / (4 cos θo cos θi) with the conductor Fresnel term of
//! the complex index eta + ik, scaled by `specular_reflectance`; one-sided. Sampling draws a
//! microfacet normal (visible normals by default) and reflects wo about it.
//!
//! The directional albedo (for `rr:albedo`) is F(cos θo) times the tabulated albedo of the
//! same lobe with F = 1 ([`microfacet_albedo`]), the table that energy compensation would use.

use super::microfacet::{Distribution, Microfacet};
use super::{BsdfFlags, BsdfSample};
use crate::math::{fresnel_conductor, Color, Vec2, Vec3};
use std::sync::OnceLock;

#[derive(Clone, Copy, Debug)]
pub struct RoughConductor {
    pub distr: Microfacet,
    /// None: a perfect mirror Fresnel factor of 1 (Mitsuba's material="none").
    pub eta_k: Option<(Color, Color)>,
    pub specular_reflectance: Color,
}

impl RoughConductor {
    #[inline]
    fn fresnel(&self, cos: f32) -> Color {
        match self.eta_k {
            None => Color::ONE,
            Some((eta, k)) => fresnel_conductor(cos, eta, k),
        }
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        let h = (wo + wi).normalize();
        let d = self.distr.d(h);
        if d == 0.0 {
            return Color::ZERO;
        }
        let g = self.distr.g(wo, wi, h);
        self.fresnel(wo.dot(h)) * self.specular_reflectance * (d * g / (4.0 * wo.z))
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let h = (wo + wi).normalize();
        if wo.dot(h) <= 0.0 || wi.dot(h) <= 0.0 {
            return 0.0;
        }
        if self.distr.sample_visible {
            self.distr.d(h) * self.distr.g1(wo, h) / (4.0 * wo.z)
        } else {
            self.distr.pdf(wo, h) / (4.0 * wi.dot(h))
        }
    }

    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let (m, pdf_m) = self.distr.sample(wo, u);
        let wi = 2.0 * wo.dot(m) * m - wo;
        if pdf_m.is_nan() || pdf_m <= 0.0 || wi.z <= 0.0 || wi.dot(m) <= 0.0 {
            return None;
        }
        let w = if self.distr.sample_visible {
            self.distr.g1(wi, m)
        } else {
            self.distr.g(wo, wi, m) * wo.dot(m) / (wo.z * m.z)
        };
        let weight = self.fresnel(wo.dot(m)) * self.specular_reflectance * w;
        let pdf = pdf_m / (4.0 * wi.dot(m));
        Some(BsdfSample { wi, weight, pdf, eta: 1.0, flags: BsdfFlags::GLOSSY_REFLECTION })
    }

    pub fn albedo(&self, wo: Vec3) -> Color {
        if wo.z <= 0.0 {
            return Color::ZERO;
        }
        self.fresnel(wo.z) * self.specular_reflectance * microfacet_albedo(&self.distr, wo)
    }
}

const ALBEDO_MU: usize = 32;
const ALBEDO_ALPHA: usize = 24;
const ALBEDO_SAMPLES: usize = 64;

/// ln α of table column j: 1e-3 … 1 (below 1e-3 the lobe loses no energy to masking).
fn alpha_of(j: usize) -> f32 {
    (1e-3f32.ln() * (1.0 - j as f32 / (ALBEDO_ALPHA - 1) as f32)).exp()
}

/// ∫ D G / (4 cos θo) dωi for F = 1: the energy an isotropic microfacet reflection lobe keeps,
/// as a function of cos θo and α, tabulated once per distribution by stratified quadrature of
/// visible-normal sampling (whose weight is G1(wi)), and interpolated bilinearly in (cos θo,
/// ln α). An anisotropic lobe averages the isotropic value over 8 azimuths of the roughness
/// projected on each, √((αu cos φ)² + (αv sin φ)²) (an approximation, within 5% of the true
/// albedo in the tests; roulette only needs a reasonable probability).
pub fn microfacet_albedo(distr: &Microfacet, wo: Vec3) -> f32 {
    static TABLES: OnceLock<[Vec<f32>; 2]> = OnceLock::new();
    let tables = TABLES.get_or_init(|| [build_table(Distribution::Beckmann), build_table(Distribution::Ggx)]);
    let t = &tables[match distr.distribution {
        Distribution::Beckmann => 0,
        Distribution::Ggx => 1,
    }];
    let lookup = |alpha: f32| {
        let alpha = alpha.clamp(1e-3, 1.0);
        let x = wo.z.clamp(0.0, 1.0) * (ALBEDO_MU - 1) as f32;
        let y = (1.0 - alpha.ln() / 1e-3f32.ln()) * (ALBEDO_ALPHA - 1) as f32;
        let (i, j) = ((x as usize).min(ALBEDO_MU - 2), (y.max(0.0) as usize).min(ALBEDO_ALPHA - 2));
        let (fx, fy) = (x - i as f32, y - j as f32);
        let at = |i: usize, j: usize| t[j * ALBEDO_MU + i];
        (1.0 - fy) * ((1.0 - fx) * at(i, j) + fx * at(i + 1, j))
            + fy * ((1.0 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1))
    };
    if distr.alpha_u == distr.alpha_v {
        return lookup(distr.alpha_u);
    }
    (0..8)
        .map(|k| {
            let (s, c) = (std::f32::consts::PI * (k as f32 + 0.5) / 8.0).sin_cos();
            lookup(((distr.alpha_u * c).powi(2) + (distr.alpha_v * s).powi(2)).sqrt())
        })
        .sum::<f32>()
        / 8.0
}

fn build_table(d: Distribution) -> Vec<f32> {
    let mut t = vec![0.0; ALBEDO_MU * ALBEDO_ALPHA];
    for j in 0..ALBEDO_ALPHA {
        let m = Microfacet::new(d, alpha_of(j), alpha_of(j), true);
        for i in 0..ALBEDO_MU {
            let mu = (i as f32 / (ALBEDO_MU - 1) as f32).max(1e-3);
            let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let mut sum = 0.0f64;
            for a in 0..ALBEDO_SAMPLES {
                for b in 0..ALBEDO_SAMPLES {
                    let u =
                        Vec2::new((a as f32 + 0.5) / ALBEDO_SAMPLES as f32, (b as f32 + 0.5) / ALBEDO_SAMPLES as f32);
                    let (h, pdf) = m.sample(wo, u);
                    let wi = 2.0 * wo.dot(h) * h - wo;
                    if pdf > 0.0 && wi.z > 0.0 {
                        sum += m.g1(wi, h) as f64;
                    }
                }
            }
            t[j * ALBEDO_MU + i] = (sum / (ALBEDO_SAMPLES * ALBEDO_SAMPLES) as f64) as f32;
        }
    }
    t
}
