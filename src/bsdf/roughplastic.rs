//! Rough plastic (Mitsuba's `roughplastic`): a diffuse base under a rough
//! dielectric coating,
//!
//! ```text
//! f = F(wo·h) D G / (4 cos θo cos θi) · specular_reflectance
//!   + ρ / (1 − R̄·[ρ if nonlinear]) · T(cos θo) T(cos θi) / (π η²)
//! ```
//!
//! where T(μ) is the coating's rough transmittance from direction μ and R̄ its internal diffuse
//! reflectance, both tabulated at construction as Mitsuba tabulates them (64 values of cos θ,
//! linear interpolation): T(μ) is the mean over normals m visible from wi of
//! G1(wt, m)·(1 − F(wi·m)) (wt the refracted direction), and R̄ twice the mean over μ of μ times
//! the mean of G1(wr, m)·F(wi·m, 1/η). Isotropic roughness only, as Mitsuba. The albedo (for
//! `rr:albedo`) comes from a third table, the specular lobe's. Sampling picks the specular lobe
//! with probability ∝ (1 − T(cos θo))·w_s against T(cos θo)(1 − w_s); the pdf is the mixture's.

use super::microfacet::{lerp_table, visible_mean, Microfacet};
use super::{BsdfFlags, BsdfSample};
use crate::math::{channel_mean, fresnel_dielectric, square_to_cosine_hemisphere, Color, Vec2, Vec3, INV_PI};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use super::microfacet::TABLE;

#[derive(Clone, Copy, Debug)]
pub struct RoughPlastic {
    pub distr: Microfacet,
    pub eta: f32,
    pub diffuse_reflectance: Color,
    pub specular_reflectance: Color,
    pub nonlinear: bool,
    spec_weight: f32,
    /// Shared by every rough plastic of the same distribution, roughness and index (computed
    /// once per process and kept, so that BSDFs stay `Copy`).
    tables: &'static Tables,
}

#[derive(Debug)]
struct Tables {
    /// T(μ) at μ = i/63 (clamped below at 1e-6).
    transmittance: [f32; TABLE],
    /// The specular lobe's albedo E_m[F(wi·m) G1(wr, m)] at the same μ (for `rr:albedo`).
    specular_albedo: [f32; TABLE],
    internal_reflectance: f32,
}

fn refract(wi: Vec3, m: Vec3, eta: f32) -> Option<Vec3> {
    // wi above the surface, m the microfacet normal, eta = n_t / n_i.
    let c = wi.dot(m);
    let inv = 1.0 / eta;
    let k = 1.0 - inv * inv * (1.0 - c * c);
    if k < 0.0 {
        return None;
    }
    Some(-wi * inv + m * (inv * c - k.sqrt()))
}

/// The tables of one (distribution, α, η), computed once and kept for the process.
fn tables_for(distr: &Microfacet, eta: f32) -> &'static Tables {
    type Key = (bool, u32, u32);
    static CACHE: OnceLock<Mutex<HashMap<Key, &'static Tables>>> = OnceLock::new();
    let key = (distr.distribution == super::microfacet::Distribution::Ggx, distr.alpha_u.to_bits(), eta.to_bits());
    let mut cache = CACHE.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    if let Some(t) = cache.get(&key) {
        return t;
    }
    // The tables integrate over visible normals whatever the lobe's own sampling mode.
    let vis = Microfacet { sample_visible: true, ..*distr };
    let mut transmittance = [0.0; TABLE];
    let mut specular_albedo = [0.0; TABLE];
    let mut internal = 0.0f64;
    // The 64 rows in parallel (the scene is being loaded: nothing else runs), summed in order.
    use rayon::prelude::*;
    let rows: Vec<(f32, f32, f32)> = (0..TABLE)
        .into_par_iter()
        .map(|i| {
            let mu = (i as f32 / (TABLE - 1) as f32).max(1e-6);
            let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
            let t = visible_mean(&vis, wi, |m| {
                let (f, ..) = fresnel_dielectric(wi.dot(m), eta);
                match refract(wi, m, eta) {
                    Some(wt) if wt.z < 0.0 => vis.g1(wt, m) * (1.0 - f),
                    _ => 0.0,
                }
            });
            let r = visible_mean(&vis, wi, |m| {
                let (f, ..) = fresnel_dielectric(wi.dot(m), 1.0 / eta);
                let wr = 2.0 * wi.dot(m) * m - wi;
                if wr.z > 0.0 {
                    vis.g1(wr, m) * f
                } else {
                    0.0
                }
            });
            let spec = visible_mean(&vis, wi, |m| {
                let (f, ..) = fresnel_dielectric(wi.dot(m), eta);
                let wr = 2.0 * wi.dot(m) * m - wi;
                if wr.z > 0.0 {
                    vis.g1(wr, m) * f
                } else {
                    0.0
                }
            });
            (t, r * mu, spec)
        })
        .collect();
    for (i, &(t, rmu, spec)) in rows.iter().enumerate() {
        transmittance[i] = t;
        internal += rmu as f64;
        specular_albedo[i] = spec;
    }
    let t: &'static Tables = Box::leak(Box::new(Tables {
        transmittance,
        specular_albedo,
        internal_reflectance: (2.0 * internal / TABLE as f64) as f32,
    }));
    cache.insert(key, t);
    t
}

impl RoughPlastic {
    pub fn new(
        distr: Microfacet,
        eta: f32,
        diffuse_reflectance: Color,
        specular_reflectance: Color,
        nonlinear: bool,
    ) -> RoughPlastic {
        let (d, s) = (channel_mean(diffuse_reflectance), channel_mean(specular_reflectance));
        RoughPlastic {
            distr,
            eta,
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
            spec_weight: s / (d + s),
            tables: tables_for(&distr, eta),
        }
    }

    fn t(&self, mu: f32) -> f32 {
        lerp_table(&self.tables.transmittance, mu)
    }

    fn spec_prob(&self, t_o: f32) -> f32 {
        super::normalized_lobe_prob((1.0 - t_o) * self.spec_weight, t_o * (1.0 - self.spec_weight))
    }

    fn diffuse_scale(&self) -> Color {
        let d = self.diffuse_reflectance;
        let r = self.tables.internal_reflectance;
        let denom = if self.nonlinear { Color::ONE - d * r } else { Color::splat(1.0 - r) };
        d / denom / (self.eta * self.eta)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        let h = (wo + wi).normalize();
        let d = self.distr.d(h);
        let spec = if d > 0.0 {
            let (f, ..) = fresnel_dielectric(wo.dot(h), self.eta);
            self.specular_reflectance * (f * d * self.distr.g(wo, wi, h) / (4.0 * wo.z))
        } else {
            Color::ZERO
        };
        spec + self.diffuse_scale() * (INV_PI * wi.z * self.t(wo.z) * self.t(wi.z))
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let ps = self.spec_prob(self.t(wo.z));
        let h = (wo + wi).normalize();
        let spec = if self.distr.sample_visible {
            self.distr.d(h) * self.distr.g1(wo, h) / (4.0 * wo.z)
        } else {
            self.distr.pdf(wo, h) / (4.0 * wi.dot(h))
        };
        ps * spec.max(0.0) + (1.0 - ps) * wi.z * INV_PI
    }

    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let ps = self.spec_prob(self.t(wo.z));
        let (wi, flags) = if u1 < ps {
            let (m, _) = self.distr.sample(wo, u2);
            (2.0 * wo.dot(m) * m - wo, BsdfFlags::GLOSSY_REFLECTION)
        } else {
            (square_to_cosine_hemisphere(u2), BsdfFlags::DIFFUSE_REFLECTION)
        };
        if wi.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wo, wi);
        if pdf <= 0.0 {
            return None;
        }
        Some(BsdfSample { wi, weight: self.eval(wo, wi) / pdf, pdf, eta: 1.0, flags })
    }

    /// Directional albedo for `rr:albedo`: the specular lobe's tabulated albedo plus the diffuse
    /// part's integral over the transmittance table (both exact up to the tables).
    pub fn albedo(&self, wo: Vec3) -> Color {
        if wo.z <= 0.0 {
            return Color::ZERO;
        }
        let spec = self.specular_reflectance * lerp_table(&self.tables.specular_albedo, wo.z);
        let n = TABLE;
        let t_mean: f32 = (0..n)
            .map(|i| {
                let mu = (i as f32 + 0.5) / n as f32;
                self.t(mu) * 2.0 * mu / n as f32
            })
            .sum();
        spec + self.diffuse_scale() * (self.t(wo.z) * t_mean)
    }
}
