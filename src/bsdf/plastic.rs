//! Smooth plastic (Mitsuba's `plastic`): a diffuse base under a smooth dielectric coating.
//! A delta specular reflection F(cos θo)·`specular_reflectance`, and a diffuse lobe
//! ρ / (1 − F̄int·[ρ if `nonlinear`]) · (1 − F(cos θo))(1 − F(cos θi)) / η² · cos θi / π, where
//! F̄int is the coating's diffuse Fresnel reflectance seen from inside (internal reflections
//! between coating and base). Sampling chooses the specular lobe with probability
//! ∝ F(cos θo)·w_s against (1 − F)(1 − w_s), w_s = mean(specular) / (mean(diffuse) +
//! mean(specular)), as Mitsuba does. One-sided.

use super::{BsdfFlags, BsdfSample};
use crate::math::{channel_mean, fresnel_dielectric, square_to_cosine_hemisphere, Color, Vec2, Vec3, INV_PI};

#[derive(Clone, Copy, Debug)]
pub struct Plastic {
    /// int_ior / ext_ior.
    pub eta: f32,
    pub diffuse_reflectance: Color,
    pub specular_reflectance: Color,
    pub nonlinear: bool,
    /// Mitsuba's `specular_sampling_weight`.
    spec_weight: f32,
    /// Diffuse Fresnel reflectance inside the coating (Egan–Hilgeman fit, as Mitsuba).
    fdr_int: f32,
    /// 1 − the diffuse Fresnel reflectance from outside (∫ (1 − F) 2μ dμ), for the albedo.
    t_ext: f32,
}

impl Plastic {
    pub fn new(eta: f32, diffuse_reflectance: Color, specular_reflectance: Color, nonlinear: bool) -> Plastic {
        let (d, s) = (channel_mean(diffuse_reflectance), channel_mean(specular_reflectance));
        let inv = 1.0 / eta;
        // Mitsuba's fresnel_diffuse_reflectance for a relative index below 1.
        let fdr_int = -1.4399 * inv * inv + 0.7099 * inv + 0.6681 + 0.0636 / inv;
        let n = 256;
        let t_ext = (0..n)
            .map(|i| {
                let mu = (i as f32 + 0.5) / n as f32;
                (1.0 - fresnel_dielectric(mu, eta).0) * 2.0 * mu / n as f32
            })
            .sum();
        Plastic { eta, diffuse_reflectance, specular_reflectance, nonlinear, spec_weight: s / (d + s), fdr_int, t_ext }
    }

    fn fresnel(&self, cos: f32) -> f32 {
        fresnel_dielectric(cos, self.eta).0
    }

    /// Probability of choosing the specular lobe at cos θo.
    fn spec_prob(&self, f_o: f32) -> f32 {
        super::normalized_lobe_prob(f_o * self.spec_weight, (1.0 - f_o) * (1.0 - self.spec_weight))
    }

    fn diffuse_scale(&self) -> Color {
        let d = self.diffuse_reflectance;
        let denom = if self.nonlinear { Color::ONE - d * self.fdr_int } else { Color::splat(1.0 - self.fdr_int) };
        d / denom / (self.eta * self.eta)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        let t = (1.0 - self.fresnel(wo.z)) * (1.0 - self.fresnel(wi.z));
        self.diffuse_scale() * (t * wi.z * INV_PI)
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        (1.0 - self.spec_prob(self.fresnel(wo.z))) * wi.z * INV_PI
    }

    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let f_o = self.fresnel(wo.z);
        let ps = self.spec_prob(f_o);
        if u1 < ps {
            let weight = self.specular_reflectance * (f_o / ps);
            return Some(BsdfSample {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight,
                pdf: ps,
                eta: 1.0,
                flags: BsdfFlags::DELTA_REFLECTION,
            });
        }
        let wi = square_to_cosine_hemisphere(u2);
        let pd = 1.0 - ps;
        if wi.z <= 0.0 || pd <= 0.0 {
            return None;
        }
        let t = (1.0 - f_o) * (1.0 - self.fresnel(wi.z));
        Some(BsdfSample {
            wi,
            weight: self.diffuse_scale() * (t / pd),
            pdf: pd * wi.z * INV_PI,
            eta: 1.0,
            flags: BsdfFlags::DIFFUSE_REFLECTION,
        })
    }

    /// Exact directional albedo: specular F(cos θo)·specular plus the diffuse lobe's integral.
    pub fn albedo(&self, wo: Vec3) -> Color {
        if wo.z <= 0.0 {
            return Color::ZERO;
        }
        let f_o = self.fresnel(wo.z);
        self.specular_reflectance * f_o + self.diffuse_scale() * ((1.0 - f_o) * self.t_ext)
    }
}
