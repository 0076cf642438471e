//! Lambertian reflection: f = ρ/π on the front side only (Mitsuba's `diffuse`).
//! Sampling is cosine-weighted, so the sample weight is exactly ρ.

use super::{BsdfFlags, BsdfSample};
use crate::math::{square_to_cosine_hemisphere, Color, Vec2, Vec3, INV_PI};

#[derive(Clone, Copy, Debug)]
pub struct Diffuse {
    pub reflectance: Color,
}

impl Diffuse {
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        self.reflectance * (INV_PI * wi.z)
    }
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        wi.z * INV_PI
    }
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = square_to_cosine_hemisphere(u);
        let pdf = wi.z * INV_PI;
        if pdf <= 0.0 {
            return None;
        }
        Some(BsdfSample { wi, weight: self.reflectance, pdf, eta: 1.0, flags: BsdfFlags::DIFFUSE_REFLECTION })
    }
}
