//! Mitsuba 0.6's `phong` (Mitsuba 3 has none): the modified Phong model, energy-normalised,
//! f·cos θi = [ρs (n+2)/(2π) max(0, R(wo)·wi)^n + ρd/π] cos θi with R(wo) the mirror direction;
//! `exponent` n (30), `specular_reflectance` ρs (0.2), `diffuse_reflectance` ρd (0.5), scaled
//! together when their sum exceeds 1 in some channel, as 0.6 does. Sampling picks the Phong
//! lobe (cos^n about R) with probability ∝ the luminance of ρs against ρd, else the cosine
//! lobe; the pdf is the mixture's. One-sided.

use super::{BsdfFlags, BsdfSample};
use crate::math::{luminance, square_to_cosine_hemisphere, Color, Frame, Vec2, Vec3, INV_PI};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Phong {
    pub diffuse_reflectance: Color,
    pub specular_reflectance: Color,
    pub exponent: f32,
    spec_weight: f32,
}

impl Phong {
    /// With 0.6's energy check: (ρs, ρd) scaled by 1/max(ρs + ρd) when that exceeds 1.
    pub fn new(diffuse: Color, specular: Color, exponent: f32) -> Phong {
        let m = (diffuse + specular).max_element();
        let (d, s) = if m > 1.0 { (diffuse / m, specular / m) } else { (diffuse, specular) };
        let (ld, ls) = (luminance(d), luminance(s));
        let spec_weight = if ld + ls > 0.0 { ls / (ld + ls) } else { 0.0 };
        Phong { diffuse_reflectance: d, specular_reflectance: s, exponent, spec_weight }
    }

    #[inline]
    fn alpha(wo: Vec3, wi: Vec3) -> f32 {
        Vec3::new(-wo.x, -wo.y, wo.z).dot(wi)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        let a = Self::alpha(wo, wi);
        let n = self.exponent;
        let spec = if a > 0.0 { (n + 2.0) / (2.0 * PI) * a.powf(n) } else { 0.0 };
        (self.specular_reflectance * spec + self.diffuse_reflectance * INV_PI) * wi.z
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let a = Self::alpha(wo, wi);
        let n = self.exponent;
        let spec = if a > 0.0 { a.powf(n) * (n + 1.0) / (2.0 * PI) } else { 0.0 };
        self.spec_weight * spec + (1.0 - self.spec_weight) * wi.z * INV_PI
    }

    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let (wi, flags) = if u1 < self.spec_weight {
            let n = self.exponent;
            let cos_a = u2.y.powf(1.0 / (n + 1.0));
            let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
            let phi = 2.0 * PI * u2.x;
            let local = Vec3::new(sin_a * phi.cos(), sin_a * phi.sin(), cos_a);
            (Frame::from_normal(Vec3::new(-wo.x, -wo.y, wo.z)).to_world(local), BsdfFlags::GLOSSY_REFLECTION)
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

    /// ρd + ρs·cos θo: exact while the Phong lobe stays above the horizon (∫ α^n cos θi dω
    /// = cos θR·2π/(n+2) by symmetry about R), an upper bound otherwise.
    pub fn albedo(&self, wo: Vec3) -> Color {
        if wo.z <= 0.0 {
            return Color::ZERO;
        }
        self.diffuse_reflectance + self.specular_reflectance * wo.z
    }
}
