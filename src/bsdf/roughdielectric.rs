//! Rough dielectric interface (Mitsuba 3's `roughdielectric`, after Walter et al. 2007):
//! microfacet reflection F·D·G / (4 |cos θo|) and refraction
//! (1 − F)·D·G·|wo·m||wi·m| / (|cos θo| (wo·m + η wi·m)²), with η the relative index seen from
//! wo's side and the radiance-transport factor 1/η² folded in (Mitsuba's formula has
//! η²·(1/η)², which is one), each scaled by `specular_reflectance` / `specular_transmittance`.
//!
//! Sampling draws a microfacet normal seen from wo's side (visible normals by default; with
//! `sample_visible = false` all normals of a distribution widened by 1.2 − 0.2·√|cos θo|, as
//! Walter et al. and Mitsuba do), chooses reflection with probability F(wo·m) and otherwise
//! refracts. Both sides are transmissive and the index flips from the inside.
//!
//! The directional albedo (for `rr:albedo`) is the energy leaving (the 1/η² radiance factor
//! undone, as for the smooth dielectric): spec_R·E[F·G1(wr)] + spec_T·E[(1 − F)·G1(wt)] over
//! normals visible from wo, tabulated per (distribution, α, η) for both sides.

use super::microfacet::{lerp_table, visible_mean, Distribution, Microfacet, TABLE};
use super::{BsdfFlags, BsdfSample};
use crate::math::{fresnel_dielectric, Color, Vec2, Vec3};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

#[derive(Clone, Copy, Debug)]
pub struct RoughDielectric {
    pub distr: Microfacet,
    /// int_ior / ext_ior.
    pub eta: f32,
    pub specular_reflectance: Color,
    pub specular_transmittance: Color,
    tables: &'static OnceLock<Tables>,
}

/// Per roughness α_k = k·ALPHA_MAX/(ALPHAS − 1): [outside, inside] × μ, the reflected and
/// transmitted energy of the isotropic lobe with colours 1. Computed on first use (only
/// `rr:albedo` asks), once per distribution and index.
#[derive(Debug)]
struct Tables {
    reflected: Vec<[[f32; TABLE]; 2]>,
    transmitted: Vec<[[f32; TABLE]; 2]>,
}

const ALPHAS: usize = 25;
const ALPHA_MAX: f32 = 1.5;

#[inline]
pub(super) fn sign(x: f32) -> f32 {
    if x < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Refraction of `wo` about `m` (Mitsuba's `refract`: cos_t and eta_ti from the Fresnel term).
#[inline]
pub(super) fn refract(wo: Vec3, m: Vec3, cos_t: f32, eta_ti: f32) -> Vec3 {
    m * (wo.dot(m) * eta_ti + cos_t) - wo * eta_ti
}

fn compute_tables(distribution: Distribution, eta: f32) -> Tables {
    let mut reflected = Vec::with_capacity(ALPHAS);
    let mut transmitted = Vec::with_capacity(ALPHAS);
    for k in 0..ALPHAS {
        let a = ALPHA_MAX * k as f32 / (ALPHAS - 1) as f32;
        let vis = Microfacet::new(distribution, a, a, true);
        let mut r = [[0.0; TABLE]; 2];
        let mut t = [[0.0; TABLE]; 2];
        for (side, e) in [eta, 1.0 / eta].into_iter().enumerate() {
            for i in 0..TABLE {
                let mu = (i as f32 / (TABLE - 1) as f32).max(1e-4);
                let wo = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
                r[side][i] = visible_mean(&vis, wo, |m| {
                    let (f, ..) = fresnel_dielectric(wo.dot(m), e);
                    let wr = 2.0 * wo.dot(m) * m - wo;
                    if wr.z > 0.0 {
                        f * vis.g1(wr, m)
                    } else {
                        0.0
                    }
                });
                t[side][i] = visible_mean(&vis, wo, |m| {
                    let (f, cos_t, _, eta_ti) = fresnel_dielectric(wo.dot(m), e);
                    let wt = refract(wo, m, cos_t, eta_ti);
                    if f < 1.0 && wt.z < 0.0 {
                        (1.0 - f) * vis.g1(wt, m)
                    } else {
                        0.0
                    }
                });
            }
        }
        reflected.push(r);
        transmitted.push(t);
    }
    Tables { reflected, transmitted }
}

/// The tables of one (distribution, η), shared by every rough dielectric that has them.
fn tables_for(distribution: Distribution, eta: f32) -> &'static OnceLock<Tables> {
    type Key = (bool, u32);
    static CACHE: OnceLock<Mutex<HashMap<Key, &'static OnceLock<Tables>>>> = OnceLock::new();
    let key = (distribution == Distribution::Ggx, eta.to_bits());
    let mut cache = CACHE.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    cache.entry(key).or_insert_with(|| Box::leak(Box::new(OnceLock::new())))
}

impl RoughDielectric {
    pub fn new(distr: Microfacet, eta: f32, specular_reflectance: Color, specular_transmittance: Color) -> Self {
        RoughDielectric {
            distr,
            eta,
            specular_reflectance,
            specular_transmittance,
            tables: tables_for(distr.distribution, eta),
        }
    }

    /// The distribution that sampling draws from at cos θo.
    #[inline]
    fn sample_distr(&self, cos_o: f32) -> Microfacet {
        if self.distr.sample_visible {
            return self.distr;
        }
        let s = 1.2 - 0.2 * cos_o.abs().sqrt();
        Microfacet { alpha_u: self.distr.alpha_u * s, alpha_v: self.distr.alpha_v * s, ..self.distr }
    }

    /// The half vector of (wo, wi) oriented up, whether wi is reflected, and η seen from wo.
    #[inline]
    fn half(&self, wo: Vec3, wi: Vec3) -> (Vec3, bool, f32) {
        let reflect = wo.z * wi.z > 0.0;
        let eta = if wo.z > 0.0 { self.eta } else { 1.0 / self.eta };
        let m = (wo + wi * if reflect { 1.0 } else { eta }).normalize_or_zero();
        (m * sign(m.z), reflect, eta)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z == 0.0 || wi.z == 0.0 {
            return Color::ZERO;
        }
        let (m, reflect, eta) = self.half(wo, wi);
        // Microfacets seen from the back on either side contribute nothing.
        if m == Vec3::ZERO || wo.dot(m) * wo.z <= 0.0 || wi.dot(m) * wi.z <= 0.0 {
            return Color::ZERO;
        }
        let d = self.distr.d(m);
        if d == 0.0 {
            return Color::ZERO;
        }
        let (f, ..) = fresnel_dielectric(wo.dot(m), self.eta);
        let g = self.distr.g(wo, wi, m);
        if reflect {
            self.specular_reflectance * (f * d * g / (4.0 * wo.z.abs()))
        } else {
            let denom = wo.dot(m) + eta * wi.dot(m);
            let v = (1.0 - f) * (d * g * wo.dot(m) * wi.dot(m) / (wo.z * denom * denom)).abs();
            self.specular_transmittance * v
        }
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z == 0.0 || wi.z == 0.0 {
            return 0.0;
        }
        let (m, reflect, eta) = self.half(wo, wi);
        if m == Vec3::ZERO || wo.dot(m) * wo.z <= 0.0 || wi.dot(m) * wi.z <= 0.0 {
            return 0.0;
        }
        let dm_dwi = if reflect {
            1.0 / (4.0 * wi.dot(m))
        } else {
            let denom = wo.dot(m) + eta * wi.dot(m);
            eta * eta * wi.dot(m) / (denom * denom)
        };
        let (f, ..) = fresnel_dielectric(wo.dot(m), self.eta);
        let pm = self.sample_distr(wo.z).pdf(wo * sign(wo.z), m);
        (pm * if reflect { f } else { 1.0 - f } * dm_dwi).abs()
    }

    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        let sd = self.sample_distr(wo.z);
        let (m, pm) = sd.sample(wo * sign(wo.z), u2);
        if pm.is_nan() || pm <= 0.0 {
            return None;
        }
        let (f, cos_t, eta_it, eta_ti) = fresnel_dielectric(wo.dot(m), self.eta);
        let reflect = u1 <= f;
        let (wi, eta, flags, prob) = if reflect {
            (2.0 * wo.dot(m) * m - wo, 1.0, BsdfFlags::GLOSSY_REFLECTION, f)
        } else {
            (refract(wo, m, cos_t, eta_ti), eta_it, BsdfFlags::GLOSSY_TRANSMISSION, 1.0 - f)
        };
        // Reflection stays on wo's side, refraction crosses.
        if (wi.z * wo.z > 0.0) != reflect || wi.z == 0.0 || prob <= 0.0 {
            return None;
        }
        if wi.dot(m) * wi.z <= 0.0 {
            return None;
        }
        let dm_dwi = if reflect {
            1.0 / (4.0 * wi.dot(m))
        } else {
            let denom = wo.dot(m) + eta_it * wi.dot(m);
            eta_it * eta_it * wi.dot(m) / (denom * denom)
        };
        let pdf = (pm * prob * dm_dwi).abs();
        let mut w = if self.distr.sample_visible {
            self.distr.g1(wi, m)
        } else {
            (self.distr.d(m) * self.distr.g(wo, wi, m) * wo.dot(m) / (pm * wo.z)).abs()
        };
        let color = if reflect {
            self.specular_reflectance
        } else {
            // Radiance is compressed by 1/η² crossing into the denser side.
            w *= eta_ti * eta_ti;
            self.specular_transmittance
        };
        if pdf.is_nan() || pdf <= 0.0 || !w.is_finite() {
            return None;
        }
        Some(BsdfSample { wi, weight: color * w, pdf, eta, flags })
    }

    /// Energy leaving for viewing direction wo (see the module docs). Anisotropic roughness
    /// enters as the roughness projected on wo's azimuth (what Smith masking of wo sees).
    pub fn albedo(&self, wo: Vec3) -> Color {
        let t = self.tables.get_or_init(|| compute_tables(self.distr.distribution, self.eta));
        let side = (wo.z < 0.0) as usize;
        let mu = wo.z.abs();
        let s2 = wo.x * wo.x + wo.y * wo.y;
        let (au, av) = (self.distr.alpha_u, self.distr.alpha_v);
        let a = if s2 > 1e-12 { (((au * wo.x).powi(2) + (av * wo.y).powi(2)) / s2).sqrt() } else { (au * av).sqrt() };
        let x = (a / ALPHA_MAX).clamp(0.0, 1.0) * (ALPHAS - 1) as f32;
        let k = (x as usize).min(ALPHAS - 2);
        let f = x - k as f32;
        let at = |k: usize| (lerp_table(&t.reflected[k][side], mu), lerp_table(&t.transmitted[k][side], mu));
        let (r0, t0) = at(k);
        let (r1, t1) = at(k + 1);
        self.specular_reflectance * (r0 + (r1 - r0) * f) + self.specular_transmittance * (t0 + (t1 - t0) * f)
    }
}
